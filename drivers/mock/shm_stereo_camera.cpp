// ShmStereoCamera: validates and maps the ring read-only, takes the newest complete slot
// under its seqlock, counts drops and torn slots, and re-opens when the writer changes.
#include "drivers/mock/shm_stereo_camera.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>

namespace scooter::drivers::mock {
namespace {

std::string hex(uint64_t value) {
  char text[24];
  std::snprintf(text, sizeof text, "0x%016llx", static_cast<unsigned long long>(value));
  return text;
}

void copy_plane(cv::Mat& dst, const std::byte* plane, const ShmRingGeometry& g) {
  const auto w = static_cast<size_t>(g.width);
  if (dst.isContinuous()) {
    copy_from_shared(dst.ptr<uint8_t>(0), plane, 0, w * static_cast<size_t>(g.height));
    return;
  }
  for (int y = 0; y < g.height; ++y) {
    copy_from_shared(dst.ptr<uint8_t>(y), plane, static_cast<size_t>(y) * w, w);
  }
}

}  // namespace

ShmStereoCamera::ShmStereoCamera(ShmCameraOptions options)
    : options_(std::move(options)),
      object_(shm_object_name("frames", options_.name)),
      geometry_{options_.width, options_.height, options_.slots} {
  check_geometry(geometry_, "shm camera " + object_);
  scratch_.left.create(geometry_.height, geometry_.width, CV_8UC1);
  scratch_.right.create(geometry_.height, geometry_.width, CV_8UC1);
}

ShmStereoCamera::OpenResult ShmStereoCamera::open_ring(std::string* error) {
  const std::string what = "shm camera " + object_;
  ShmMapping m = ShmMapping::open_existing(object_, false);
  if (!m) {
    const int err = errno;
    if (err == ENOENT || err == EAGAIN) {
      *error = what + ": no ring yet (is the writer, e.g. scooter-sim --serve, running?)";
      return OpenResult::kAbsent;
    }
    *error = what + ": cannot open: " + std::strerror(err);
    return OpenResult::kRefused;
  }
  if (m.size() < sizeof(ShmRingHeader)) {
    *error = what + ": bad header: the object has " + std::to_string(m.size()) +
             " bytes, less than the " + std::to_string(sizeof(ShmRingHeader)) + "-byte header";
    return OpenResult::kRefused;
  }
  const ShmRingHeader* h = ring_header(m.data());
  const uint64_t magic = h->magic.load(std::memory_order_acquire);
  if (magic == 0) {
    *error = what + ": the writer is still creating the ring";
    return OpenResult::kAbsent;
  }
  if (magic != kShmRingMagic) {
    *error = what + ": bad header: magic " + hex(magic) + ", expected " + hex(kShmRingMagic) +
             " (not a scooterd frame ring)";
    return OpenResult::kRefused;
  }
  if (h->version != kShmRingVersion || h->header_bytes != sizeof(ShmRingHeader)) {
    *error = what + ": bad header: version " + std::to_string(h->version) + " with a " +
             std::to_string(h->header_bytes) + "-byte header, expected version " +
             std::to_string(kShmRingVersion) + " with " + std::to_string(sizeof(ShmRingHeader)) +
             " (writer and reader from different builds)";
    return OpenResult::kRefused;
  }
  const ShmRingGeometry found{static_cast<int>(h->width), static_cast<int>(h->height),
                              static_cast<int>(h->slot_count)};
  if (!(found == geometry_)) {
    *error = what + ": wrong geometry: the ring holds " + found.to_string() + ", expected " +
             geometry_.to_string() + " (as configured for this camera)";
    return OpenResult::kRefused;
  }
  if (h->slot_bytes != geometry_.slot_bytes() || h->total_bytes != geometry_.total_bytes() ||
      m.size() < geometry_.total_bytes()) {
    *error = what + ": bad header: " + std::to_string(m.size()) + " bytes with slots of " +
             std::to_string(h->slot_bytes) + ", expected " +
             std::to_string(geometry_.total_bytes()) + " with slots of " +
             std::to_string(geometry_.slot_bytes()) + " (truncated or corrupt)";
    return OpenResult::kRefused;
  }
  if (h->writer_state.load(std::memory_order_acquire) ==
      static_cast<uint32_t>(ShmWriterState::kAbandoned)) {
    *error = what + ": the ring is being replaced by a new writer";
    return OpenResult::kAbsent;
  }
  generation_ = h->generation.load(std::memory_order_acquire);
  seen_published_ = h->published.load(std::memory_order_acquire);
  // Frame indices go on across writers (a re-attached ring keeps them, a replacing one
  // starts at the old count), so nothing delivered before is delivered again. Only a ring
  // made anew from nothing starts over.
  if (taken_any_ && m.inode() != (mapping_ ? mapping_.inode() : 0) &&
      h->first_index <= last_index_) {
    taken_any_ = false;
  }
  mapping_ = std::move(m);
  reopen_pending_ = false;
  return OpenResult::kOpened;
}

bool ShmStereoCamera::start(std::string* error) {
  std::string message;
  opened_once_ = false;
  taken_any_ = false;
  switch (open_ring(&message)) {
    case OpenResult::kOpened:
      state_ = CameraState::kStreaming;
      opened_once_ = true;
      last_error_.clear();
      last_progress_ns_ = -1;
      return true;
    case OpenResult::kAbsent:
      state_ = CameraState::kLost;
      last_error_ = message;
      spdlog::info("{}; waiting for it", message);
      next_reopen_ns_ = 0;
      backoff_ns_ = options_.reopen_backoff_min_ns;
      return true;
    case OpenResult::kRefused:
      state_ = CameraState::kStopped;
      last_error_ = message;
      if (error != nullptr) *error = message;
      return false;
  }
  return false;
}

void ShmStereoCamera::stop() {
  mapping_ = ShmMapping();
  state_ = CameraState::kStopped;
  reopen_pending_ = false;
}

bool ShmStereoCamera::ring_replaced() const {
  const ShmRingHeader* h = ring_header(mapping_.data());
  return h->generation.load(std::memory_order_acquire) != generation_ ||
         h->writer_state.load(std::memory_order_acquire) ==
             static_cast<uint32_t>(ShmWriterState::kAbandoned);
}

void ShmStereoCamera::lose(int64_t now_ns, const std::string& why) {
  state_ = CameraState::kLost;
  reopen_pending_ = true;
  last_error_ = why;
  next_reopen_ns_ = now_ns;  // the first attempt is immediate
  backoff_ns_ = options_.reopen_backoff_min_ns;
}

bool ShmStereoCamera::read_slot(uint64_t index, StereoFrame& out) {
  const ShmSlotHeader* slot = ring_slot(mapping_.data(), geometry_, index);
  // Seqlock read: the sequence, the data with acquire loads (see copy_from_shared), the
  // sequence again; any change means the writer came by during the copy.
  const uint64_t before = slot->seq.load(std::memory_order_acquire);
  if (before != 2 * index + 2) return false;  // being written, or already overwritten
  const int64_t timestamp_ns = slot->timestamp_ns.load(std::memory_order_acquire);
  copy_plane(scratch_.left, ring_plane(mapping_.data(), geometry_, index, 0), geometry_);
  copy_plane(scratch_.right, ring_plane(mapping_.data(), geometry_, index, 1), geometry_);
  if (slot->seq.load(std::memory_order_relaxed) != before) return false;
  scratch_.left.copyTo(out.left);  // no allocation once out has the ring's size
  scratch_.right.copyTo(out.right);
  out.timestamp_ns = timestamp_ns;
  out.sequence = index;
  return true;
}

bool ShmStereoCamera::latest(StereoFrame& out) {
  if ((state_ != CameraState::kStreaming && state_ != CameraState::kStalled) || reopen_pending_) {
    return false;
  }
  if (ring_replaced()) {
    lose(now_ns_, "shm camera " + object_ + ": the writer restarted");
    return false;
  }
  const ShmRingHeader* h = ring_header(mapping_.data());
  for (int attempt = 0; attempt < 2; ++attempt) {
    const uint64_t published = h->published.load(std::memory_order_acquire);
    if (published <= h->first_index) return false;
    const uint64_t k = published - 1;
    if (taken_any_ && k <= last_index_) return false;
    const bool ok = read_slot(k, out);
    if (taken_any_ && k > last_index_ + 1) stats_.dropped += k - last_index_ - 1;
    taken_any_ = true;
    last_index_ = k;
    if (ok) {
      ++stats_.frames;
      state_ = CameraState::kStreaming;
      return true;
    }
    ++torn_;
    ++stats_.buffer_errors;
    if (auto count = torn_log_.allow(now_ns_)) {
      spdlog::warn("shm camera {}: frame {} was overwritten while read, skipped ({} torn)", object_,
                   k, *count);
    }
  }
  return false;
}

void ShmStereoCamera::service(int64_t now_ns) {
  now_ns_ = now_ns;
  if (state_ == CameraState::kStopped) return;
  if ((state_ == CameraState::kStreaming || state_ == CameraState::kStalled) && !reopen_pending_ &&
      ring_replaced()) {
    lose(now_ns, "shm camera " + object_ + ": the writer restarted");
  }
  if (state_ == CameraState::kLost) {
    if (now_ns < next_reopen_ns_) return;
    std::string message;
    switch (open_ring(&message)) {
      case OpenResult::kOpened:
        if (opened_once_) ++stats_.reopens;
        opened_once_ = true;
        state_ = CameraState::kStreaming;
        last_error_.clear();
        last_progress_ns_ = now_ns;
        backoff_ns_ = options_.reopen_backoff_min_ns;
        spdlog::info("shm camera {}: ring opened (generation {})", object_, generation_);
        return;
      case OpenResult::kAbsent:
      case OpenResult::kRefused:
        last_error_ = message;
        if (auto count = lost_log_.allow(now_ns)) {
          spdlog::warn("{} (retrying, {} attempts)", message, *count);
        }
        next_reopen_ns_ = now_ns + backoff_ns_;
        backoff_ns_ = std::min(2 * backoff_ns_, options_.reopen_backoff_max_ns);
        return;
    }
  }
  const uint64_t published =
      ring_header(mapping_.data())->published.load(std::memory_order_acquire);
  if (published != seen_published_ || last_progress_ns_ < 0) {
    seen_published_ = published;
    last_progress_ns_ = now_ns;
    if (state_ == CameraState::kStalled) state_ = CameraState::kStreaming;
    return;
  }
  if (now_ns - last_progress_ns_ <= options_.stall_timeout_ns) return;
  if (state_ == CameraState::kStreaming) {
    state_ = CameraState::kStalled;
    ++stats_.stalls;
    next_reopen_ns_ = now_ns;
    spdlog::warn("shm camera {}: no new frame for {} ms", object_,
                 (now_ns - last_progress_ns_) / 1'000'000);
  }
  // A stalled writer may have been replaced behind our back (object removed and made anew).
  if (now_ns >= next_reopen_ns_) {
    next_reopen_ns_ = now_ns + options_.reopen_backoff_max_ns;
    if (ShmMapping::inode_of(object_) != mapping_.inode()) {
      lose(now_ns, "shm camera " + object_ + ": the ring was replaced");
      service(now_ns);  // kLost now: re-open at once
    }
  }
}

}  // namespace scooter::drivers::mock
