// The recorder's decorators and its writer thread (see recorder.hpp).
#include "drivers/recorder.hpp"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>

#include "drivers/image_codec.hpp"
#include "rt/atomic_file.hpp"
#include "rt/crc32.hpp"

namespace scooter::drivers {
namespace {

constexpr int64_t kNoTime = std::numeric_limits<int64_t>::min();

std::span<const uint8_t> as_bytes(const void* data, size_t size) {
  return {static_cast<const uint8_t*>(data), size};
}

std::string errno_text(int error) {
  return std::error_code(error, std::generic_category()).message();
}

std::string crc_hex(uint32_t crc) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%08x", crc);
  return buf;
}

// Everything written so far on the file system of path reaches the disk (syncfs), and the
// directory itself (fsync); false with errno on failure.
bool sync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return false;
  const bool ok = ::syncfs(fd) == 0 && ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  errno = saved;
  return ok;
}

}  // namespace

// A file written front to back by the writer thread, its CRC and size kept as it grows.
class Recorder::StreamFile {
 public:
  StreamFile(std::string directory, std::string name)
      : name_(std::move(name)), path_(directory + "/" + name_) {
    file_ = std::fopen(path_.c_str(), "wbx");
    if (file_ == nullptr) {
      throw std::runtime_error("recording " + path_ + ": cannot create: " + errno_text(errno));
    }
  }
  ~StreamFile() {
    if (file_ != nullptr) std::fclose(file_);
  }
  void write(std::span<const uint8_t> bytes) {
    if (std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size()) {
      throw std::runtime_error("recording " + path_ + ": write failed: " + errno_text(errno));
    }
    crc_ = rt::crc32(bytes, crc_);
    bytes_ += bytes.size();
  }
  // Flushed to the kernel; finish() syncs the whole file system once (syncfs) before the
  // manifest, instead of one fsync per frame file.
  FileEntry close() {
    const bool flushed = std::fflush(file_) == 0;
    const int saved = errno;
    const bool closed = std::fclose(file_) == 0;
    file_ = nullptr;
    if (!flushed || !closed) {
      throw std::runtime_error("recording " + path_ +
                               ": flush failed: " + errno_text(flushed ? errno : saved));
    }
    return {name_, bytes_, crc_};
  }

 private:
  std::string name_;
  std::string path_;
  std::FILE* file_ = nullptr;
  uint32_t crc_ = 0;
  uint64_t bytes_ = 0;
};

// ---- the decorators (the loop's thread) ----

size_t RecordingCanBus::read(std::span<CanFrame> out) {
  const size_t n = bus_.read(out);
  for (size_t i = 0; i < n; ++i) recorder_.push_can(out[i], CanDirection::kRx);
  return n;
}

bool RecordingCanBus::write(const CanFrame& frame) {
  const bool ok = bus_.write(frame);
  if (ok) recorder_.push_can(frame, CanDirection::kTx);
  return ok;
}

void RecordingCanBus::service(int64_t now_ns) {
  recorder_.note_time(now_ns);
  bus_.service(now_ns);
}

bool RecordingStereoCamera::latest(StereoFrame& out) {
  if (!camera_.latest(out)) return false;
  recorder_.push_frame(out);
  return true;
}

void RecordingStereoCamera::service(int64_t now_ns) {
  recorder_.note_time(now_ns);
  camera_.service(now_ns);
}

// ---- the recorder ----

Recorder::Recorder(RecorderOptions options)
    : options_(std::move(options)),
      can_queue_(options_.can_queue_frames == 0 ? 1 : options_.can_queue_frames),
      start_ns_(kNoTime),
      last_ns_(kNoTime) {
  const std::string& dir = options_.directory;
  const std::string quoted = "recording directory '" + dir + "'";
  if (dir.empty()) throw std::runtime_error("recording: expected a directory, got ''");
  if (options_.can_queue_frames == 0 || options_.frame_slots == 0) {
    throw std::runtime_error(quoted + ": the CAN queue and the frame slots need at least 1 entry");
  }
  if (options_.png_compression < 0 || options_.png_compression > 9) {
    throw std::runtime_error(quoted + ": PNG compression " +
                             std::to_string(options_.png_compression) + ", expected 0..9");
  }
  if (options_.can_interface.empty() || options_.can_interface.size() > 15 ||
      options_.can_interface.find_first_of(" \t()#") != std::string::npos) {
    throw std::runtime_error(quoted + ": CAN interface name '" + options_.can_interface +
                             "', expected 1 to 15 characters without blanks, '(', ')' or '#'");
  }
  std::error_code ec;
  if (std::filesystem::exists(dir, ec) && !std::filesystem::is_empty(dir, ec)) {
    throw std::runtime_error(quoted +
                             " exists and is not empty: refusing to overwrite a recording");
  }
  std::filesystem::create_directories(dir + "/frames", ec);
  if (ec) throw std::runtime_error(quoted + ": cannot create it: " + ec.message());

  if (options_.log_time_offset_ns) {
    log_offset_ns_ = *options_.log_time_offset_ns;
  } else {
    timespec real{}, mono{};
    ::clock_gettime(CLOCK_REALTIME, &real);
    ::clock_gettime(CLOCK_MONOTONIC, &mono);
    const int64_t ns =
        (real.tv_sec - mono.tv_sec) * 1'000'000'000LL + (real.tv_nsec - mono.tv_nsec);
    log_offset_ns_ = ns / 1000 * 1000;
  }
  if (log_offset_ns_ % 1000 != 0) {
    throw std::runtime_error(quoted + ": the log time offset must be whole microseconds");
  }
  {
    StreamFile config(dir, "config.toml");
    config.write(as_bytes(options_.config_toml.data(), options_.config_toml.size()));
    files_.push_back(config.close());
  }
  can_log_ = std::make_unique<StreamFile>(dir, "can.log");
  index_ = std::make_unique<StreamFile>(dir, "frames/index.csv");
  const std::string header = "sequence,timestamp_ns,read_ns,left,right\n";
  index_->write(as_bytes(header.data(), header.size()));
  png_.reserve(1 << 20);
}

void Recorder::start() {
  if (writer_.joinable() || finished_) return;
  writer_ = std::thread([this] { run_writer(); });
}

Recorder::~Recorder() {
  if (finished_) return;
  try {
    finish();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
  }
}

CanBus& Recorder::record(CanBus& bus) {
  if (writer_.joinable()) throw std::runtime_error("recording: record() after start()");
  if (can_) throw std::runtime_error("recording: a CAN bus is already recorded");
  can_.reset(new RecordingCanBus(*this, bus));
  return *can_;
}

StereoCamera& Recorder::record(StereoCamera& camera) {
  if (writer_.joinable()) throw std::runtime_error("recording: record() after start()");
  if (camera_) throw std::runtime_error("recording: a camera is already recorded");
  if (camera.width() <= 0 || camera.height() <= 0) {
    throw std::runtime_error("recording: the camera has no image size (" +
                             std::to_string(camera.width()) + "x" +
                             std::to_string(camera.height()) + ")");
  }
  width_ = camera.width();
  height_ = camera.height();
  // The slots exist before the writer can see them: the queues' release/acquire publish them.
  slots_.resize(options_.frame_slots);
  for (FrameSlot& s : slots_) {
    // Written once now, so that the loop's first copies do not fault the pages in.
    s.left = cv::Mat::zeros(height_, width_, CV_8UC1);
    s.right = cv::Mat::zeros(height_, width_, CV_8UC1);
  }
  free_slots_ = std::make_unique<rt::SpscQueue<uint32_t>>(slots_.size());
  filled_slots_ = std::make_unique<rt::SpscQueue<uint32_t>>(slots_.size());
  for (uint32_t i = 0; i < slots_.size(); ++i) free_slots_->try_push(i);
  camera_.reset(new RecordingStereoCamera(*this, camera));
  return *camera_;
}

void Recorder::note_time(int64_t now_ns) {
  int64_t expected = kNoTime;
  start_ns_.compare_exchange_strong(expected, now_ns, std::memory_order_relaxed);
  last_ns_.store(now_ns, std::memory_order_relaxed);
}

void Recorder::push_can(const CanFrame& frame, CanDirection direction) {
  if (!taking_.load(std::memory_order_relaxed)) return;
  CanItem item;
  item.frame = frame;
  item.direction = direction;
  if (can_queue_.try_push(item)) {
    can_pushed_.fetch_add(1, std::memory_order_release);
  } else {
    can_dropped_.fetch_add(1, std::memory_order_relaxed);
  }
}

void Recorder::push_frame(const StereoFrame& frame) {
  if (!taking_.load(std::memory_order_relaxed) || !free_slots_) return;
  uint32_t index = 0;
  if (frame.left.rows != height_ || frame.left.cols != width_ ||
      frame.right.size != frame.left.size || frame.left.type() != CV_8UC1 ||
      frame.right.type() != CV_8UC1 || !free_slots_->try_pop(index)) {
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  FrameSlot& slot = slots_[index];
  frame.left.copyTo(slot.left);  // same size and type: no allocation
  frame.right.copyTo(slot.right);
  slot.timestamp_ns = frame.timestamp_ns;
  slot.sequence = frame.sequence;
  slot.read_ns = last_ns_.load(std::memory_order_relaxed);
  filled_slots_->try_push(index);  // never full: it holds at most every slot once
  frames_pushed_.fetch_add(1, std::memory_order_release);
}

bool Recorder::idle() const {
  return can_done_.load(std::memory_order_acquire) == can_pushed_.load(std::memory_order_acquire) &&
         frames_done_.load(std::memory_order_acquire) ==
             frames_pushed_.load(std::memory_order_acquire);
}

bool Recorder::has_room(size_t can_frames) const {
  const size_t can_free = can_queue_.capacity() - can_queue_.size_approx();
  return can_free >= can_frames && (!free_slots_ || free_slots_->size_approx() > 0);
}

RecordingCounts Recorder::counts() const {
  if (finished_) return final_counts_;
  RecordingCounts c;
  c.can_rx = can_rx_.load(std::memory_order_relaxed);
  c.can_tx = can_tx_.load(std::memory_order_relaxed);
  c.can_dropped = can_dropped_.load(std::memory_order_relaxed);
  c.frames_written = frames_done_.load(std::memory_order_relaxed);
  c.frames_dropped = frames_dropped_.load(std::memory_order_relaxed);
  return c;
}

// ---- the writer thread ----

void Recorder::fail(const std::string& what) {
  if (error_.empty()) error_ = what;
}

void Recorder::write_can(const CanItem& item) {
  char line[kCandumpLineMax];
  CanFrame frame = item.frame;
  frame.timestamp_ns += log_offset_ns_;
  const size_t n = format_candump_line(frame, item.direction, options_.can_interface, line);
  line[n] = '\n';  // the longest line leaves room for it
  can_log_->write(as_bytes(line, n + 1));
  (item.direction == CanDirection::kRx ? can_rx_ : can_tx_).fetch_add(1, std::memory_order_relaxed);
}

void Recorder::write_frame(FrameSlot& slot) {
  ++frame_number_;
  char stem[32];
  std::snprintf(stem, sizeof(stem), "%06llu", static_cast<unsigned long long>(frame_number_));
  std::string names[2];
  const cv::Mat* images[2] = {&slot.left, &slot.right};
  const char* sides[2] = {"left", "right"};
  for (int i = 0; i < 2; ++i) {
    names[i] = std::string(stem) + "-" + sides[i] + ".png";
    std::string why;
    if (!encode_png(*images[i], options_.png_compression, png_, &why)) {
      throw std::runtime_error("recording " + options_.directory + "/frames/" + names[i] +
                               ": PNG encoding failed: " + why);
    }
    StreamFile file(options_.directory, "frames/" + names[i]);
    file.write(png_);
    files_.push_back(file.close());
  }
  const std::string row = std::to_string(slot.sequence) + "," + std::to_string(slot.timestamp_ns) +
                          "," + std::to_string(slot.read_ns) + "," + names[0] + "," + names[1] +
                          "\n";
  index_->write(as_bytes(row.data(), row.size()));
}

bool Recorder::write_pending() {
  bool any = false;
  CanItem item;
  while (can_queue_.try_pop(item)) {
    any = true;
    if (error_.empty()) {
      try {
        write_can(item);
      } catch (const std::exception& e) {
        fail(e.what());
      }
    }
    can_done_.fetch_add(1, std::memory_order_release);
  }
  uint32_t index = 0;
  while (filled_slots_ && filled_slots_->try_pop(index)) {
    any = true;
    if (error_.empty()) {
      try {
        write_frame(slots_[index]);
      } catch (const std::exception& e) {
        fail(e.what());
      }
    }
    free_slots_->try_push(index);
    frames_done_.fetch_add(1, std::memory_order_release);
  }
  return any;
}

void Recorder::run_writer() {
  while (!stop_writer_.load(std::memory_order_acquire)) {
    if (!write_pending()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  write_pending();
}

RecordingCounts Recorder::finish() {
  if (finished_) return final_counts_;
  finished_ = true;
  taking_.store(false, std::memory_order_relaxed);
  stop_writer_.store(true, std::memory_order_release);
  if (writer_.joinable()) {
    writer_.join();
  } else {
    write_pending();  // never started: write what was queued here
  }
  final_counts_.can_rx = can_rx_.load();
  final_counts_.can_tx = can_tx_.load();
  final_counts_.can_dropped = can_dropped_.load();
  final_counts_.frames_written = frame_number_;
  final_counts_.frames_dropped = frames_dropped_.load();
  if (!error_.empty()) {
    final_counts_.frames_written = 0;
    throw std::runtime_error(error_ + " (no manifest written: the recording is incomplete)");
  }
  files_.push_back(can_log_->close());
  files_.push_back(index_->close());
  can_log_.reset();
  index_.reset();

  nlohmann::ordered_json manifest;
  manifest["format"] = kRecordingFormat;
  manifest["version"] = kRecordingVersion;
  const int64_t start = start_ns_.load();
  const int64_t last = last_ns_.load();
  manifest["start_time_ns"] = start == kNoTime ? 0 : start;
  manifest["end_time_ns"] = last == kNoTime ? 0 : last;
  manifest["can_interface"] = options_.can_interface;
  manifest["can_log_time_offset_ns"] = log_offset_ns_;
  manifest["frame_width"] = width_;
  manifest["frame_height"] = height_;
  manifest["counts"] = {{"can_rx", final_counts_.can_rx},
                        {"can_tx", final_counts_.can_tx},
                        {"can_dropped", final_counts_.can_dropped},
                        {"frames_written", final_counts_.frames_written},
                        {"frames_dropped", final_counts_.frames_dropped}};
  nlohmann::ordered_json files = nlohmann::ordered_json::object();
  for (const FileEntry& f : files_) {
    files[f.name] = {{"bytes", f.bytes}, {"crc32", crc_hex(f.crc)}};
  }
  manifest["files"] = std::move(files);
  const std::string text = manifest.dump(1) + "\n";
  const std::string frames_dir = options_.directory + "/frames";
  if (!sync_path(frames_dir, O_RDONLY | O_DIRECTORY)) {
    throw std::runtime_error("recording " + frames_dir + ": sync failed: " + errno_text(errno));
  }
  try {
    rt::write_file_atomically(options_.directory + "/manifest.json",
                              as_bytes(text.data(), text.size()));
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("recording: ") + e.what());
  }
  return final_counts_;
}

}  // namespace scooter::drivers
