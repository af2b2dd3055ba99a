// Stereo renderer of the 2.5-D world (vertical textured surfaces, plain box tops, shaded
// floor and ceiling): one ray per column per camera of a rectified pair on the pan head,
// DESIGN.md section 7. Allocation-free after construction; true depth per column too.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "sim/geometry.hpp"
#include "sim/random.hpp"
#include "sim/texture.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

// The stereo camera as mounted: intrinsics of both (rectified) cameras, the baseline and
// where the pan axis sits in the robot frame (origin at the front wheel, x forward).
struct CameraModel {
  double focal_px = 420.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
  int width = 640;
  int height = 480;
  double baseline_m = 0.12;
  double head_offset_x_m = -0.3;  // pan axis in the robot frame
  double head_offset_y_m = 0.0;
  double camera_height_m = 1.1;  // optical centres above the floor
};

struct RenderOptions {
  double noise_sigma = 0.0;  // additive Gaussian pixel noise, grey levels (0 = off)
  uint64_t noise_seed = 1;
  // Calibration error of the right camera against the ideal rectified pair.
  double right_dy_px = 0.0;    // vertical offset of its principal point
  double right_yaw_rad = 0.0;  // rotation about the vertical axis (+ = left)
  double near_m = 0.05;        // surfaces nearer than this along the axis are not drawn
};

enum class Eye : uint8_t { kLeft, kRight };

// A camera's optical centre on the floor plane and its viewing direction (world yaw).
struct CameraPose {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  double yaw = 0.0;
};

// Ground truth for one image column: the nearest surface the column's ray meets.
struct ColumnTruth {
  double depth_m = 0.0;  // along the optical axis; +inf when nothing is hit
  int surface = -1;      // index into the renderer's surfaces, -1 for none
  double u_m = 0.0;      // where along that surface (texture coordinate u)
};

struct StereoTruth {
  std::vector<ColumnTruth> left;
  std::vector<ColumnTruth> right;
};

class StereoRenderer {
 public:
  StereoRenderer(const World& world, Phase phase, const CameraModel& camera,
                 const RenderOptions& options = {});

  // Moves the boxes to their places for a phase and sets that phase's light. No allocation.
  void set_phase(Phase phase);
  void set_light(double light);

  CameraPose camera_pose(const Pose2& robot, double pan_rad, Eye eye) const;
  const CameraModel& camera() const { return camera_; }
  const std::vector<Surface>& surfaces() const { return surfaces_; }
  const SurfaceTexture& texture(size_t surface) const { return textures_[surface]; }

  // Renders the pair seen from the robot pose (front wheel) with the head at pan_rad.
  // left/right are (re)allocated only when their size or type is wrong; truth (optional)
  // is filled per column, its vectors sized once by the renderer.
  void render(const Pose2& robot, double pan_rad, cv::Mat& left, cv::Mat& right,
              StereoTruth* truth = nullptr);

 private:
  struct Hit {
    double depth;
    double u_m;
    int surface;
  };

  void render_eye(const CameraPose& pose, double cy, const std::vector<uint8_t>& bg, cv::Mat& out,
                  std::vector<ColumnTruth>* truth);
  void update_background();
  void add_noise(cv::Mat& image);

  World world_;
  CameraModel camera_;
  RenderOptions options_;
  Phase phase_;
  double light_ = 1.0;
  std::vector<Surface> surfaces_;
  std::vector<SurfaceTexture> textures_;
  std::vector<float> shade_;         // per surface: orientation shading
  std::vector<uint8_t> background_;  // per row: floor/ceiling grey with the light applied
  std::vector<uint8_t> background_right_;
  std::vector<uint8_t> top_grey_;  // per surface: grey of its box's top with the light applied
  std::vector<Hit> hits_;          // per-column scratch
  std::vector<int32_t> column_;    // one texture column blended and lit (scratch)
  cv::Mat transposed_;             // width x height scratch (one row per image column)
  std::vector<int16_t> noise_table_;
  Rng noise_rng_;
};

}  // namespace scooter::sim
