// The `sim` camera backend: a StereoCamera whose pairs the lockstep runner renders from the
// plant's true pose and pan at the camera's frame times. The daemon takes them through the
// same interface as from V4L2.
#pragma once

#include "drivers/stereo_camera.hpp"
#include "sim/renderer.hpp"

namespace scooter::sim {

class SimStereoCamera final : public drivers::StereoCamera {
 public:
  SimStereoCamera(StereoRenderer& renderer, int64_t frame_period_ns);

  // The runner: renders a pair when a frame is due at now_ns. Allocation-free.
  bool capture(int64_t now_ns, const Pose2& pose, double pan_rad);

  bool start(std::string* error) override;
  void stop() override { streaming_ = false; }
  bool latest(drivers::StereoFrame& out) override;
  drivers::CameraState state() const override {
    return streaming_ ? drivers::CameraState::kStreaming : drivers::CameraState::kStopped;
  }
  drivers::CameraStats stats() const override { return stats_; }
  int width() const override { return renderer_.camera().width; }
  int height() const override { return renderer_.camera().height; }

  // Fault injection: a camera that stops delivering.
  void set_stalled(bool stalled) { stalled_ = stalled; }

 private:
  StereoRenderer& renderer_;
  int64_t frame_period_ns_;
  int64_t next_frame_ns_ = 0;
  cv::Mat left_, right_;
  int64_t timestamp_ns_ = 0;
  uint64_t sequence_ = 0;
  bool fresh_ = false;
  bool streaming_ = false;
  bool stalled_ = false;
  drivers::CameraStats stats_;
};

}  // namespace scooter::sim
