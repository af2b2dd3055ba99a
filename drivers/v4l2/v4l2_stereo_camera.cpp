// The V4L2 stereo camera (see v4l2_stereo_camera.hpp).
#include "drivers/v4l2/v4l2_stereo_camera.hpp"

#include <linux/videodev2.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>
#include <stdexcept>

#include "drivers/image_codec.hpp"

namespace scooter::drivers::v4l2 {
namespace {

constexpr int64_t kNsPerMs = 1'000'000;

uint32_t fourcc_of(CameraPixelFormat format) {
  switch (format) {
    case CameraPixelFormat::kGrey:
      return V4L2_PIX_FMT_GREY;
    case CameraPixelFormat::kYuyv:
      return V4L2_PIX_FMT_YUYV;
    case CameraPixelFormat::kMjpg:
      return V4L2_PIX_FMT_MJPEG;
  }
  return V4L2_PIX_FMT_GREY;
}

int64_t ms_to_ns(double ms) {
  return static_cast<int64_t>(std::llround(ms * 1e6));
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("camera options: " + what);
}

void prepare(cv::Mat& image, int width, int height) {
  if (image.rows != height || image.cols != width || image.type() != CV_8UC1) {
    image.create(height, width, CV_8UC1);
  }
}

}  // namespace

V4l2StereoCamera::V4l2StereoCamera(CameraOptions options, V4l2System& sys, GpioLines* trigger)
    : options_(std::move(options)), sys_(sys), trigger_(trigger) {
  const size_t expected = options_.side_by_side ? 1 : 2;
  require(options_.devices.size() == expected,
          "devices: " + std::to_string(options_.devices.size()) + " given, expected " +
              std::to_string(expected) +
              (options_.side_by_side ? " (one side-by-side device)" : " (left and right)"));
  for (const auto& device : options_.devices) {
    require(!device.empty(), "devices: an empty device path");
  }
  require(expected == 1 || options_.devices[0] != options_.devices[1],
          "devices: left and right are both " + options_.devices[0] +
              " (for one side-by-side device set side_by_side)");
  require(options_.width > 0 && options_.width <= 8192,
          "width " + std::to_string(options_.width) + " px, expected 1..8192");
  require(options_.height > 0 && options_.height <= 8192,
          "height " + std::to_string(options_.height) + " px, expected 1..8192");
  require(options_.fps > 0.0 && options_.fps <= 1000.0,
          "fps " + std::to_string(options_.fps) + ", expected 0 < fps <= 1000");
  require(options_.buffers >= kMinBuffers && options_.buffers <= 32,
          "buffers " + std::to_string(options_.buffers) + ", expected " +
              std::to_string(kMinBuffers) + "..32");
  const double half_period_ms = 500.0 / options_.fps;
  require(options_.pair_tolerance_ms >= 0.0 && options_.pair_tolerance_ms < half_period_ms,
          "pair_tolerance_ms " + std::to_string(options_.pair_tolerance_ms) +
              ", expected 0 <= tolerance < half the frame period (" +
              std::to_string(half_period_ms) + " ms at " + std::to_string(options_.fps) + " fps)");
  require(options_.stall_timeout_ms > 0.0,
          "stall_timeout_ms " + std::to_string(options_.stall_timeout_ms) + ", expected > 0");
  require(options_.reopen_backoff_ms > 0.0 &&
              options_.reopen_backoff_max_ms >= options_.reopen_backoff_ms,
          "reopen_backoff_ms " + std::to_string(options_.reopen_backoff_ms) +
              " / reopen_backoff_max_ms " + std::to_string(options_.reopen_backoff_max_ms) +
              ", expected 0 < backoff <= max");
  for (const auto& path : options_.devices) {
    devices_.push_back(std::make_unique<V4l2Device>(sys_, path));
  }
  views_.resize(devices_.size());
  backoff_ns_ = ms_to_ns(options_.reopen_backoff_ms);
}

V4l2StereoCamera::~V4l2StereoCamera() {
  stop();
}

bool V4l2StereoCamera::open_all(std::string* error) {
  const std::vector<uint32_t> accepted = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
  const auto width = static_cast<uint32_t>(options_.width * (options_.side_by_side ? 2 : 1));
  const auto height = static_cast<uint32_t>(options_.height);
  int granted = options_.buffers;
  for (size_t i = 0; i < devices_.size(); ++i) {
    V4l2Device& device = *devices_[i];
    if (!device.open(error) ||
        !device.set_format(fourcc_of(options_.format), width, height, accepted, error) ||
        !device.set_frame_rate(options_.fps, error) ||
        !device.allocate_buffers(options_.buffers, kMinBuffers, error)) {
      close_all();
      return false;
    }
    views_[i].assign(static_cast<size_t>(device.buffer_count()), BufferView{});
    granted = std::min(granted, device.buffer_count());
    if (device.format().fourcc == V4L2_PIX_FMT_MJPEG) {
      decoded_[i].create(static_cast<int>(height), static_cast<int>(width), CV_8UC1);
    }
  }
  pairer_.reset(static_cast<size_t>(granted - 1), ms_to_ns(options_.pair_tolerance_ms));
  pending_sbs_.reset();
  for (size_t i = 0; i < devices_.size(); ++i) {
    if (!devices_[i]->stream_on(error)) {
      close_all();
      return false;
    }
  }
  have_sequence_ = {};
  return true;
}

void V4l2StereoCamera::close_all() {
  pairer_.release_all();
  pairer_.clear_released();
  pending_sbs_.reset();
  for (auto& device : devices_) device->close();
}

bool V4l2StereoCamera::start(std::string* error) {
  stop();
  std::string message;
  if (!open_all(&message)) {
    if (error != nullptr) *error = message;
    last_error_ = message;
    return false;
  }
  state_ = CameraState::kStreaming;
  have_progress_time_ = false;
  next_reopen_ns_ = -1;
  backoff_ns_ = ms_to_ns(options_.reopen_backoff_ms);
  for (const auto& device : devices_) {
    spdlog::info("camera {} ({}): streaming {} {}x{} at {:.3f} fps with {} buffers", device->path(),
                 device->card(), fourcc_to_string(device->format().fourcc), device->format().width,
                 device->format().height, device->frame_rate(), device->buffer_count());
  }
  return true;
}

void V4l2StereoCamera::stop() {
  close_all();
  state_ = CameraState::kStopped;
}

void V4l2StereoCamera::lose(const std::string& reason) {
  close_all();
  state_ = CameraState::kLost;
  last_error_ = reason;
  next_reopen_ns_ = -1;  // scheduled by the next service()
  spdlog::error("{}; closed, reopening with backoff", reason);
}

void V4l2StereoCamera::buffer_error(size_t device, const char* what, uint32_t index,
                                    uint32_t bytes_used) {
  ++stats_.buffer_errors;
  ++device_stats_[device].buffer_errors;
  if (auto count = buffer_error_log_.allow(log_now_ns_)) {
    spdlog::warn("camera {}: buffer {} {} ({} bytes used); re-queued ({} such since last report)",
                 devices_[device]->path(), index, what, bytes_used, *count);
  }
}

void V4l2StereoCamera::requeue(size_t device, uint32_t index) {
  if (!devices_[device]->is_open()) return;
  const int ret = devices_[device]->requeue(index);
  if (ret == -ENODEV) {
    lose("camera " + devices_[device]->path() + ": VIDIOC_QBUF: device gone (ENODEV)");
  } else if (ret < 0) {
    // The buffer leaves circulation; the watchdog notices if none are left.
    if (auto count = buffer_error_log_.allow(log_now_ns_)) {
      spdlog::warn("camera {}: VIDIOC_QBUF {} failed: {} ({} since last report)",
                   devices_[device]->path(), index, std::strerror(-ret), *count);
    }
  }
}

void V4l2StereoCamera::requeue_released() {
  // Copy out first: requeue() may lose the device, which clears the list.
  for (size_t k = 0; k < pairer_.released().size(); ++k) {
    const auto released = pairer_.released()[k];
    requeue(static_cast<size_t>(released.side), released.index);
    if (state_ == CameraState::kLost) return;
  }
  pairer_.clear_released();
}

bool V4l2StereoCamera::valid(size_t device, const CapturedBuffer& buffer) {
  const DeviceFormat& format = devices_[device]->format();
  if (buffer.error_flag) {
    buffer_error(device, "flagged V4L2_BUF_FLAG_ERROR", buffer.index, buffer.bytes_used);
    return false;
  }
  if (format.fourcc == V4L2_PIX_FMT_MJPEG) {
    // A JPEG starts with the SOI marker FF D8; anything shorter than a header is truncated.
    if (buffer.bytes_used < 4 || buffer.data[0] != 0xFF || buffer.data[1] != 0xD8) {
      buffer_error(device, "is not a JPEG image (no SOI marker)", buffer.index, buffer.bytes_used);
      return false;
    }
  } else if (buffer.bytes_used < format.bytes_per_line * format.height) {
    buffer_error(device, "is too short for the image", buffer.index, buffer.bytes_used);
    return false;
  }
  return true;
}

void V4l2StereoCamera::accept(size_t device, const CapturedBuffer& buffer) {
  DeviceStats& figures = device_stats_[device];
  if (have_sequence_[device] && buffer.sequence > figures.last_sequence + 1) {
    figures.sequence_gaps += buffer.sequence - figures.last_sequence - 1;
  }
  have_sequence_[device] = true;
  figures.last_sequence = buffer.sequence;
  ++figures.frames;
  views_[device][buffer.index] = BufferView{buffer.data, buffer.bytes_used};
  const HeldFrame frame{buffer.index, buffer.timestamp_ns, buffer.sequence};
  if (options_.side_by_side) {
    if (pending_sbs_) {
      ++sbs_dropped_;
      requeue(0, pending_sbs_->index);
      if (state_ == CameraState::kLost) return;
    }
    pending_sbs_ = frame;
    pending_number_ = ++sbs_captured_;
    return;
  }
  pairer_.add(device == 0 ? Side::kLeft : Side::kRight, frame);
  requeue_released();
}

// One buffer from a device: false when it has none ready (or is lost).
bool V4l2StereoCamera::dequeue_one(size_t device) {
  CapturedBuffer buffer;
  int err = 0;
  switch (devices_[device]->dequeue(&buffer, &err)) {
    case DequeueResult::kEmpty:
      return false;
    case DequeueResult::kLost:
      lose("camera " + devices_[device]->path() + ": VIDIOC_DQBUF: device gone (ENODEV)");
      return false;
    case DequeueResult::kFailed:
      if (auto count = buffer_error_log_.allow(log_now_ns_)) {
        spdlog::warn("camera {}: VIDIOC_DQBUF failed: {} ({} since last report)",
                     devices_[device]->path(), std::strerror(-err), *count);
      }
      return false;
    case DequeueResult::kBuffer:
      break;
  }
  if (!buffer.monotonic_clock && device_stats_[device].frames == 0) {
    spdlog::warn("camera {}: buffer timestamps are not CLOCK_MONOTONIC; pairing may suffer",
                 devices_[device]->path());
  }
  if (valid(device, buffer)) {
    accept(device, buffer);
  } else {
    requeue(device, buffer.index);
  }
  return state_ != CameraState::kLost;
}

void V4l2StereoCamera::drain() {
  std::array<pollfd, 2> fds{};
  const auto count = static_cast<nfds_t>(devices_.size());
  for (size_t i = 0; i < devices_.size(); ++i) {
    fds[i] = pollfd{devices_[i]->fd(), POLLIN, 0};
  }
  int ready = -EINTR;
  for (int attempt = 0; attempt < 8 && ready == -EINTR; ++attempt) {
    ready = sys_.poll(fds.data(), count, 0);
  }
  if (ready <= 0) return;  // nothing ready, or a poll error the watchdog will notice
  // POLLERR/POLLHUP too: DQBUF tells what happened (ENODEV after an unplug).
  std::array<bool, 2> pending{};
  for (size_t i = 0; i < devices_.size(); ++i) {
    pending[i] = (fds[i].revents & (POLLIN | POLLERR | POLLHUP)) != 0;
  }
  // One buffer from each device in turn, so both cameras reach the pairer in time order.
  // Bounded: every buffer at most twice per call.
  const int bound = 2 * std::max(devices_.front()->buffer_count(), devices_.back()->buffer_count());
  for (int round = 0; round < bound && (pending[0] || pending[1]); ++round) {
    for (size_t i = 0; i < devices_.size(); ++i) {
      if (!pending[i]) continue;
      pending[i] = dequeue_one(i);
      if (state_ == CameraState::kLost) return;
    }
  }
}

bool V4l2StereoCamera::convert(size_t device, uint32_t index, int x_offset, cv::Mat& dst) {
  const DeviceFormat& format = devices_[device]->format();
  const BufferView& view = views_[device][index];
  const int full_width = static_cast<int>(format.width);
  const int height = static_cast<int>(format.height);
  const cv::Rect roi(x_offset, 0, options_.width, options_.height);
  prepare(dst, options_.width, options_.height);
  // OpenCV wraps the mmap'd memory without copying; the single copy is into dst.
  auto* data = const_cast<uint8_t*>(view.data);  // NOLINT: read-only use of the header
  switch (format.fourcc) {
    case V4L2_PIX_FMT_GREY: {
      const cv::Mat src(height, full_width, CV_8UC1, data, format.bytes_per_line);
      src(roi).copyTo(dst);
      return true;
    }
    case V4L2_PIX_FMT_YUYV: {
      // Y0 U0 Y1 V0: the Y plane is channel 0 of a two-channel image.
      const cv::Mat src(height, full_width, CV_8UC2, data, format.bytes_per_line);
      cv::extractChannel(src(roi), dst, 0);
      return true;
    }
    case V4L2_PIX_FMT_MJPEG: {
      cv::Mat& decoded = decoded_[device];
      // Side by side: one decode serves both halves (x_offset > 0 reuses the left's).
      if (x_offset == 0) {
        if (!decode_jpeg({view.data, view.bytes_used}, decoded, nullptr)) {
          decoded.release();
        }
        if (decoded.rows != height || decoded.cols != full_width || decoded.type() != CV_8UC1) {
          buffer_error(device, "did not decode to the negotiated size", index, view.bytes_used);
          decoded.create(height, full_width, CV_8UC1);  // ready for the next one
          return false;
        }
      }
      decoded(roi).copyTo(dst);
      return true;
    }
    default:
      return false;
  }
}

bool V4l2StereoCamera::latest(StereoFrame& out) {
  if (state_ != CameraState::kStreaming && state_ != CameraState::kStalled) return false;
  drain();
  if (state_ == CameraState::kLost) return false;
  bool ok = false;
  if (options_.side_by_side) {
    if (!pending_sbs_) return false;
    const HeldFrame frame = *pending_sbs_;
    pending_sbs_.reset();
    ok = convert(0, frame.index, 0, out.left) && convert(0, frame.index, options_.width, out.right);
    out.timestamp_ns = frame.timestamp_ns;
    requeue(0, frame.index);
  } else {
    auto pair = pairer_.take();
    if (!pair) return false;
    ok = convert(0, pair->left.index, 0, out.left) && convert(1, pair->right.index, 0, out.right);
    out.timestamp_ns = pair->timestamp_ns();
    pending_number_ = pair->number;
    requeue(0, pair->left.index);
    if (state_ != CameraState::kLost) requeue(1, pair->right.index);
  }
  if (!ok) return false;
  out.sequence = pending_number_;
  ++stats_.frames;
  return true;
}

void V4l2StereoCamera::pulse_trigger(int64_t now_ns) {
  if (trigger_ == nullptr || !trigger_->has(GpioLine::kCameraTrigger)) return;
  const auto period_ns = static_cast<int64_t>(std::llround(1e9 / options_.fps));
  if (trigger_pulses_ > 0 && now_ns < next_trigger_ns_) return;
  trigger_->set(GpioLine::kCameraTrigger, true);
  trigger_->set(GpioLine::kCameraTrigger, false);
  ++trigger_pulses_;
  // Keep the frame rate's phase; skip periods that passed without a service() call.
  next_trigger_ns_ = trigger_pulses_ == 1 ? now_ns + period_ns : next_trigger_ns_ + period_ns;
  if (next_trigger_ns_ <= now_ns) next_trigger_ns_ = now_ns + period_ns;
}

void V4l2StereoCamera::service(int64_t now_ns) {
  log_now_ns_ = now_ns;
  if (state_ == CameraState::kStopped) return;
  if (state_ == CameraState::kLost) {
    if (next_reopen_ns_ < 0) next_reopen_ns_ = now_ns + backoff_ns_;
    if (now_ns < next_reopen_ns_) return;
    std::string error;
    if (!open_all(&error)) {
      last_error_ = error;
      backoff_ns_ = std::min(2 * backoff_ns_, ms_to_ns(options_.reopen_backoff_max_ms));
      next_reopen_ns_ = now_ns + backoff_ns_;
      if (auto count = reopen_log_.allow(now_ns)) {
        spdlog::warn("{}; retrying in {} ms ({} attempts since last report)", error,
                     backoff_ns_ / kNsPerMs, *count);
      }
      return;
    }
    ++stats_.reopens;
    spdlog::info("camera {}: reopened", options_.devices.front());
    state_ = CameraState::kStreaming;
    backoff_ns_ = ms_to_ns(options_.reopen_backoff_ms);
    next_reopen_ns_ = -1;
    have_progress_time_ = false;
  }
  drain();
  if (state_ == CameraState::kLost) return;
  // Dequeue watchdog: a device without a good frame for stall_timeout_ms stalls the pair.
  const int64_t timeout_ns = ms_to_ns(options_.stall_timeout_ms);
  int stalled = -1;
  for (size_t i = 0; i < devices_.size(); ++i) {
    if (!have_progress_time_ || device_stats_[i].frames != frames_at_service_[i]) {
      frames_at_service_[i] = device_stats_[i].frames;
      last_progress_ns_[i] = now_ns;
    } else if (now_ns - last_progress_ns_[i] > timeout_ns && stalled < 0) {
      stalled = static_cast<int>(i);
    }
  }
  have_progress_time_ = true;
  if (stalled >= 0 && state_ == CameraState::kStreaming) {
    state_ = CameraState::kStalled;
    ++stats_.stalls;
    const auto device = static_cast<size_t>(stalled);
    spdlog::warn("camera {}: no frame for {} ms (stall timeout {} ms)", devices_[device]->path(),
                 (now_ns - last_progress_ns_[device]) / kNsPerMs, options_.stall_timeout_ms);
  } else if (stalled < 0 && state_ == CameraState::kStalled) {
    state_ = CameraState::kStreaming;
    spdlog::info("camera {}: frames again after a stall", options_.devices.front());
  }
  pulse_trigger(now_ns);
}

CameraStats V4l2StereoCamera::stats() const {
  CameraStats stats = stats_;
  stats.dropped = sbs_dropped_ + pairer_.dropped_pairs();
  stats.pairing_failures = pairer_.pairing_failures();
  return stats;
}

}  // namespace scooter::drivers::v4l2
