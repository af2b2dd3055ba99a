// Procedural surface textures, fixed to the surface: generated once at start-up in
// surface coordinates (u along the wall, v = height) with a mip pyramid, and sampled
// bilinearly at the level matching the pixel footprint so distant textures do not alias.
#pragma once

#include <opencv2/core/mat.hpp>
#include <vector>

#include "sim/world.hpp"

namespace scooter::sim {

class SurfaceTexture {
 public:
  // Texture for a surface of the given length (m) and height (m).
  SurfaceTexture(const SurfaceStyle& style, double length_m, double height_m);

  // Level 0 texel size, m.
  double texel_m() const { return texel_m_; }
  int levels() const { return static_cast<int>(levels_.size()); }
  // Level l, stored transposed: row = texel along u, column = texel along v (so one image
  // column of a wall reads contiguous memory). CV_8UC1, grey 0..255 before lighting.
  const cv::Mat& level(int l) const { return levels_[static_cast<size_t>(l)]; }
  // The level whose texel best matches a pixel footprint of footprint_m (m).
  int level_for(double footprint_m) const;
  // Bilinear sample at (u_m, v_m) on level l, grey 0..255 (for tests and tools).
  double sample(double u_m, double v_m, int l = 0) const;

 private:
  double texel_m_ = 0.01;
  std::vector<cv::Mat> levels_;
};

}  // namespace scooter::sim
