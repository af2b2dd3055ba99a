// A synthetic scene for the visual-map filter's tests: textured squares at the pinhole
// projections of 3D points on a far wall, so that every landmark's image position is an exact,
// known function of the camera position and heading.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "estimation/visual_map_filter.hpp"

namespace scooter::estimation::test {

struct BlobScene {
  static constexpr int kWidth = 320;
  static constexpr int kHeight = 240;
  static constexpr double kFocal = 250.0;
  static constexpr double kCx = 159.5;
  static constexpr double kCy = 119.5;
  static constexpr int kHalf = 7;  // a square is 15 x 15 px

  std::vector<Eigen::Vector3d> points;  // world x, y and height above the camera
  std::vector<cv::Mat> textures;

  BlobScene() {
    std::mt19937 rng(11);
    std::uniform_int_distribution<int> grey(0, 255);
    // A wall at x = 5 m, points on a 4 x 3 lattice, slightly irregular.
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 3; ++j) {
        points.emplace_back(5.0 + 0.3 * ((i + j) % 2), -1.5 + 1.0 * i + 0.07 * j,
                            -0.6 + 0.6 * j + 0.05 * i);
        cv::Mat t(2 * kHalf + 1, 2 * kHalf + 1, CV_8UC1);
        for (int y = 0; y < t.rows; ++y)
          for (int x = 0; x < t.cols; ++x) t.at<uint8_t>(y, x) = static_cast<uint8_t>(grey(rng));
        textures.push_back(t);
      }
    }
  }

  // The exact image position of point k from a camera at c looking along yaw.
  Eigen::Vector2d project(size_t k, const Eigen::Vector2d& c, double yaw) const {
    const Eigen::Vector3d& p = points[k];
    const double dx = p.x() - c.x(), dy = p.y() - c.y();
    const double forward = std::cos(yaw) * dx + std::sin(yaw) * dy;
    const double left = -std::sin(yaw) * dx + std::cos(yaw) * dy;
    return {kCx - kFocal * left / forward, kCy - kFocal * p.z() / forward};
  }

  cv::Mat render(const Eigen::Vector2d& c, double yaw) const {
    cv::Mat im(kHeight, kWidth, CV_8UC1, cv::Scalar(128));
    for (size_t k = 0; k < points.size(); ++k) {
      const Eigen::Vector2d uv = project(k, c, yaw);
      const int x = static_cast<int>(std::lround(uv.x())) - kHalf;
      const int y = static_cast<int>(std::lround(uv.y())) - kHalf;
      if (x < 0 || y < 0 || x + 2 * kHalf >= kWidth || y + 2 * kHalf >= kHeight) continue;
      textures[k].copyTo(im(cv::Rect(x, y, 2 * kHalf + 1, 2 * kHalf + 1)));
    }
    return im;
  }

  static VisualMapFilterParams params() {
    VisualMapFilterParams p;
    p.attention.window_px = 11;
    p.attention.suppression_px = 8;
    p.attention.border_px = 8;
    p.attention.max_candidates = 20;
    p.patch_px = 11;
    p.pca_dims = 10;
    p.match_threshold = 0.6;
    p.search_radius_px = 40.0;
    p.min_observations = 5;
    p.new_image_distance_m = 0.1;
    p.focal_px = kFocal;
    p.cx_px = kCx;
    p.cy_px = kCy;
    p.head_offset_m = Eigen::Vector2d(-0.3, 0.0);
    return p;
  }

  // A filter trained on a grid of robot poses at heading 0 (the map heading), pan 0.
  VisualMapFilter trained(const PoseEstimate& start,
                          const VisualMapFilterParams& filter_params = params()) const {
    VisualMapFilter f(filter_params, MotionParams{}, kWidth, kHeight, start);
    // Centre first (it gives the appearance subspace), then the rest.
    std::vector<Eigen::Vector2d> grid = {{0.5, 0.0}};
    for (int i = 0; i <= 5; ++i)
      for (int j = 0; j <= 5; ++j) {
        const Eigen::Vector2d p(0.0 + 0.2 * i, -0.5 + 0.2 * j);
        if ((p - grid.front()).norm() > 1e-9) grid.push_back(p);
      }
    for (const Eigen::Vector2d& p : grid) {
      const Eigen::Vector3d pose(p.x(), p.y(), 0.0);
      f.insert(render(f.camera_position(pose), 0.0), pose, 0.0);
    }
    return f;
  }
};

}  // namespace scooter::estimation::test
