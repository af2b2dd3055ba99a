// The V4L2 stereo camera (DESIGN.md section 6): two capture devices paired by buffer
// timestamp, or one side-by-side device split in two. GREY is copied, YUYV reduced to its
// Y plane in the one copy, MJPG decoded with OpenCV. Buffers flagged as errors or too short
// are counted and re-queued; a lost device (ENODEV) is closed and reopened with backoff from
// service(); a dequeue watchdog marks a stalled camera. All calls come from one thread (the
// loop); latest() and service() never wait.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "drivers/gpio_lines.hpp"
#include "drivers/stereo_camera.hpp"
#include "drivers/stereo_camera_factory.hpp"
#include "drivers/v4l2/frame_pairer.hpp"
#include "drivers/v4l2/v4l2_device.hpp"
#include "drivers/v4l2/v4l2_system.hpp"
#include "rt/log.hpp"

namespace scooter::drivers::v4l2 {

// Fewer mmap buffers than this per device and streaming cannot keep one queued while
// one is held for the newest pair.
inline constexpr int kMinBuffers = 2;

// Per-device figures beyond CameraStats.
struct DeviceStats {
  uint64_t frames = 0;         // good buffers dequeued
  uint64_t sequence_gaps = 0;  // frames the kernel dropped (missing sequence numbers)
  uint64_t buffer_errors = 0;  // V4L2_BUF_FLAG_ERROR, too short, undecodable
  uint32_t last_sequence = 0;
};

class V4l2StereoCamera final : public StereoCamera {
 public:
  // Throws std::invalid_argument naming the option and what was expected.
  explicit V4l2StereoCamera(CameraOptions options, V4l2System& sys = kernel_v4l2_system(),
                            GpioLines* trigger = nullptr);
  ~V4l2StereoCamera() override;

  bool start(std::string* error) override;
  void stop() override;
  bool latest(StereoFrame& out) override;
  CameraState state() const override { return state_; }
  CameraStats stats() const override;
  int width() const override { return options_.width; }
  int height() const override { return options_.height; }
  void service(int64_t now_ns) override;

  // Device 0 is the left camera (or the side-by-side device), 1 the right one.
  DeviceStats device_stats(size_t device) const { return device_stats_[device]; }
  // Why the camera was last lost, or why the last reopen failed; empty if never.
  const std::string& last_error() const { return last_error_; }
  // When service() next tries to reopen a lost camera (-1: not scheduled yet).
  int64_t next_reopen_ns() const { return next_reopen_ns_; }
  uint64_t trigger_pulses() const { return trigger_pulses_; }
  size_t device_count() const { return devices_.size(); }
  const V4l2Device& device(size_t index) const { return *devices_[index]; }

 private:
  bool open_all(std::string* error);
  void close_all();
  void lose(const std::string& reason);
  void drain();
  bool dequeue_one(size_t device);
  void accept(size_t device, const CapturedBuffer& buffer);
  bool valid(size_t device, const CapturedBuffer& buffer);
  void requeue(size_t device, uint32_t index);
  void requeue_released();
  bool convert(size_t device, uint32_t index, int x_offset, cv::Mat& dst);
  void buffer_error(size_t device, const char* what, uint32_t index, uint32_t bytes_used);
  void pulse_trigger(int64_t now_ns);

  CameraOptions options_;
  V4l2System& sys_;
  GpioLines* trigger_;
  std::vector<std::unique_ptr<V4l2Device>> devices_;
  CameraState state_ = CameraState::kStopped;

  // Where each held buffer's data is, by device and index (set on dequeue).
  struct BufferView {
    const uint8_t* data = nullptr;
    uint32_t bytes_used = 0;
  };
  std::vector<std::vector<BufferView>> views_;
  FramePairer pairer_;                    // two devices
  std::optional<HeldFrame> pending_sbs_;  // side by side: the newest buffer
  uint64_t sbs_captured_ = 0;
  uint64_t sbs_dropped_ = 0;
  uint64_t pending_number_ = 0;
  std::array<cv::Mat, 2> decoded_;  // MJPG decode targets, preallocated per device

  std::array<DeviceStats, 2> device_stats_{};
  std::array<bool, 2> have_sequence_{};
  CameraStats stats_{};
  std::array<uint64_t, 2> frames_at_service_{};  // watchdog: good frames per device
  std::array<int64_t, 2> last_progress_ns_{};
  bool have_progress_time_ = false;
  int64_t backoff_ns_ = 0;
  int64_t next_reopen_ns_ = -1;
  int64_t next_trigger_ns_ = 0;
  uint64_t trigger_pulses_ = 0;
  std::string last_error_;
  rt::RateLimiter buffer_error_log_;
  rt::RateLimiter reopen_log_;
  int64_t log_now_ns_ = 0;  // the time of the last service() call, for rate limiting
};

}  // namespace scooter::drivers::v4l2
