// Replaying the frames of a recording (see replay_stereo_camera.hpp).
#include "drivers/replay/replay_stereo_camera.hpp"

#include <algorithm>
#include <chrono>

#include "drivers/image_codec.hpp"
#include "drivers/replay/recording.hpp"
#include "rt/atomic_file.hpp"

namespace scooter::drivers::replay {

namespace {

// NNNNNN<suffix>: six or more digits, then "-left.png" or "-right.png".
bool is_frame_name(std::string_view name, std::string_view suffix) {
  if (name.size() < 6 + suffix.size() || !name.ends_with(suffix)) return false;
  const std::string_view digits = name.substr(0, name.size() - suffix.size());
  return std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::vector<std::string_view> split(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  size_t begin = 0;
  while (true) {
    const size_t end = line.find(sep, begin);
    out.push_back(line.substr(begin, end - begin));
    if (end == std::string_view::npos) break;
    begin = end + 1;
  }
  return out;
}

bool parse_int(std::string_view text, int64_t& out) {
  if (text.empty() || text.size() > 19) return false;
  int64_t v = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  out = v;
  return true;
}

// A recorded frame as an 8-bit grey image; empty when it cannot be read or decoded.
cv::Mat read_png(const std::string& path) {
  cv::Mat image;
  try {
    if (!decode_png(rt::read_file(path), image, nullptr)) image.release();
  } catch (const std::exception&) {
    image.release();
  }
  return image;
}

}  // namespace

ReplayStereoCamera::ReplayStereoCamera(const std::string& directory, size_t ring_slots)
    : slots_(ring_slots == 0 ? 1 : ring_slots) {
  const Recording recording(directory);
  start_ns_ = recording.start_time_ns();
  width_ = recording.frame_width();
  height_ = recording.frame_height();
  const std::string where = recording.where() + "frames/index.csv";
  const uint64_t lines = recording.read_lines("frames/index.csv", [&](uint64_t line_number,
                                                                      std::string_view line) {
    const std::string at = where + " line " + std::to_string(line_number) + ": ";
    if (line_number == 1) {
      if (line != "sequence,timestamp_ns,read_ns,left,right") {
        throw RecordingError(at + "expected the header 'sequence,timestamp_ns,read_ns,left,right'" +
                             ", got '" + std::string(line) + "'");
      }
      return;
    }
    const std::vector<std::string_view> f = split(line, ',');
    int64_t seq = 0, ts = 0, read = 0;
    if (f.size() != 5 || !parse_int(f[0], seq) || !parse_int(f[1], ts) || !parse_int(f[2], read)) {
      throw RecordingError(at + "expected SEQUENCE,TIMESTAMP_NS,READ_NS,LEFT,RIGHT with " +
                           "non-negative integers, got '" + std::string(line) + "'");
    }
    Entry e;
    e.sequence = static_cast<uint64_t>(seq);
    e.timestamp_ns = ts;
    e.read_ns = read;
    for (int side = 0; side < 2; ++side) {
      const std::string name(f[3 + side]);
      if (!is_frame_name(name, side == 0 ? "-left.png" : "-right.png")) {
        throw RecordingError(at + "bad file name '" + name + "', expected NNNNNN-" +
                             (side == 0 ? "left" : "right") + ".png");
      }
      (void)recording.read_checked("frames/" + name);  // present, size and CRC as recorded
      (side == 0 ? e.left : e.right) = directory + "/frames/" + name;
    }
    if (!entries_.empty()) {
      const Entry& prev = entries_.back();
      if (e.sequence <= prev.sequence || e.timestamp_ns < prev.timestamp_ns ||
          e.read_ns < prev.read_ns) {
        throw RecordingError(at + "sequence must increase and the times must not decrease " +
                             "(previous line: sequence " + std::to_string(prev.sequence) + ")");
      }
    }
    entries_.push_back(std::move(e));
  });
  if (lines == 0) throw RecordingError(where + ": empty (no header)");
  if (entries_.size() != recording.frames_written()) {
    throw RecordingError(where + ": " + std::to_string(entries_.size()) +
                         " pairs, the manifest says " + std::to_string(recording.frames_written()));
  }
  if (!entries_.empty()) {
    const cv::Mat first = read_png(entries_.front().left);
    if (first.type() != CV_8UC1 || first.cols != width_ || first.rows != height_) {
      throw RecordingError(recording.where() + entries_.front().left +
                           ": expected an 8-bit grey image of " + std::to_string(width_) + "x" +
                           std::to_string(height_) + " (manifest frame_width, frame_height)");
    }
  }
  for (Slot& s : slots_) {
    s.left = cv::Mat::zeros(height_, width_, CV_8UC1);
    s.right = cv::Mat::zeros(height_, width_, CV_8UC1);
  }
}

ReplayStereoCamera::~ReplayStereoCamera() {
  stop();
}

bool ReplayStereoCamera::start(std::string*) {
  if (reader_.joinable()) return true;
  stop_reader_.store(false);
  reader_ = std::thread([this] { run_reader(); });
  state_ = CameraState::kStreaming;
  return true;
}

void ReplayStereoCamera::stop() {
  stop_reader_.store(true, std::memory_order_release);
  if (reader_.joinable()) reader_.join();
  state_ = CameraState::kStopped;
}

void ReplayStereoCamera::set_base(int64_t now_ns) {
  if (based_) return;
  based_ = true;
  offset_ns_ = now_ns - start_ns_;
}

void ReplayStereoCamera::service(int64_t now_ns) {
  set_base(now_ns);
  now_ns_ = now_ns;
}

int64_t ReplayStereoCamera::due_entry(int64_t now_ns) {
  if (cursor_ < next_) cursor_ = next_;
  while (cursor_ < entries_.size() && entries_[cursor_].read_ns + offset_ns_ <= now_ns) ++cursor_;
  return cursor_ > next_ ? static_cast<int64_t>(cursor_) - 1 : -1;
}

bool ReplayStereoCamera::ready(int64_t now_ns) {
  set_base(now_ns);
  const int64_t k = due_entry(now_ns);
  if (k < 0) return true;
  if (wanted_.load(std::memory_order_relaxed) < static_cast<size_t>(k)) {
    wanted_.store(static_cast<size_t>(k), std::memory_order_release);
  }
  const Slot& slot = slots_[static_cast<size_t>(k) % slots_.size()];
  return slot.entry.load(std::memory_order_acquire) == k;
}

bool ReplayStereoCamera::latest(StereoFrame& out) {
  if (!based_ || state_ != CameraState::kStreaming) return false;
  const int64_t k = due_entry(now_ns_);
  if (k < 0) return false;
  // Entries before k will not be delivered: the reader may reuse their slots.
  if (wanted_.load(std::memory_order_relaxed) < static_cast<size_t>(k)) {
    wanted_.store(static_cast<size_t>(k), std::memory_order_release);
  }
  Slot& slot = slots_[static_cast<size_t>(k) % slots_.size()];
  if (slot.entry.load(std::memory_order_acquire) != k) return false;  // not decoded yet
  const size_t passed = static_cast<size_t>(k) - next_;
  next_ = static_cast<size_t>(k) + 1;
  stats_.dropped += passed;
  const bool failed = slot.failed.load(std::memory_order_relaxed);
  if (!failed) {
    slot.left.copyTo(out.left);  // same size: no allocation once out is allocated
    slot.right.copyTo(out.right);
  }
  // Only now may the reader reuse the slot: releasing it before the copy let the reader
  // decode entry k + slots into it while it was being copied (a torn pair under load).
  wanted_.store(next_, std::memory_order_release);
  if (failed) {
    ++stats_.buffer_errors;
    return false;
  }
  const Entry& e = entries_[static_cast<size_t>(k)];
  out.timestamp_ns = e.timestamp_ns + offset_ns_;
  out.sequence = e.sequence;
  ++stats_.frames;
  return true;
}

void ReplayStereoCamera::run_reader() {
  size_t i = 0;
  const size_t n = slots_.size();
  while (!stop_reader_.load(std::memory_order_acquire) && i < entries_.size()) {
    const size_t wanted = wanted_.load(std::memory_order_acquire);
    if (i < wanted) i = wanted;
    if (i >= entries_.size()) break;
    if (i >= wanted + n) {  // the ring is full of pairs not yet delivered
      std::this_thread::sleep_for(std::chrono::microseconds(500));
      continue;
    }
    Slot& slot = slots_[i % n];
    if (slot.entry.load(std::memory_order_relaxed) == static_cast<int64_t>(i)) {
      ++i;
      continue;
    }
    slot.entry.store(-1, std::memory_order_release);
    const Entry& e = entries_[i];
    const cv::Mat left = read_png(e.left);
    const cv::Mat right = read_png(e.right);
    const bool ok = left.type() == CV_8UC1 && right.type() == CV_8UC1 && left.cols == width_ &&
                    left.rows == height_ && right.size == left.size;
    if (ok) {
      left.copyTo(slot.left);
      right.copyTo(slot.right);
    }
    slot.failed.store(!ok, std::memory_order_relaxed);
    slot.entry.store(static_cast<int64_t>(i), std::memory_order_release);
    ++i;
  }
}

}  // namespace scooter::drivers::replay
