// The in-process rendered stereo camera (see sim_camera.hpp).
#include "sim/sim_camera.hpp"

namespace scooter::sim {

SimStereoCamera::SimStereoCamera(StereoRenderer& renderer, int64_t frame_period_ns)
    : renderer_(renderer),
      frame_period_ns_(frame_period_ns),
      left_(renderer.camera().height, renderer.camera().width, CV_8UC1),
      right_(renderer.camera().height, renderer.camera().width, CV_8UC1) {}

bool SimStereoCamera::start(std::string*) {
  streaming_ = true;
  return true;
}

bool SimStereoCamera::capture(int64_t now_ns, const Pose2& pose, double pan_rad) {
  if (!streaming_ || stalled_ || now_ns < next_frame_ns_) return false;
  next_frame_ns_ = now_ns + frame_period_ns_;
  renderer_.render(pose, pan_rad, left_, right_);
  if (fresh_) ++stats_.dropped;  // the previous pair was never taken
  timestamp_ns_ = now_ns;
  ++sequence_;
  fresh_ = true;
  return true;
}

bool SimStereoCamera::latest(drivers::StereoFrame& out) {
  if (!fresh_) return false;
  left_.copyTo(out.left);
  right_.copyTo(out.right);
  out.timestamp_ns = timestamp_ns_;
  out.sequence = sequence_;
  fresh_ = false;
  ++stats_.frames;
  return true;
}

}  // namespace scooter::sim
