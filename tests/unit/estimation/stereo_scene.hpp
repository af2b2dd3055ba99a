// Exact synthetic stereo pairs for the stereo tests and benchmark: textured planes
// ray-cast into both cameras of a rectified pair, with the right camera's true depth
// per pixel, so every disparity and every object point has a ground truth.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "estimation/observation.hpp"
#include "estimation/stereo_params.hpp"

namespace scooter::estimation::testing {

// The small rectified pair most stereo tests use: 320 x 240, f = 250 px, 0.24 m baseline
// (disparity 60 px at 1 m, 10 px at 6 m).
inline CameraModel small_camera() {
  CameraModel c;
  c.width = 320;
  c.height = 240;
  c.focal_px = 250.0;
  c.cx_px = 159.5;
  c.cy_px = 119.5;
  c.baseline_m = 0.24;
  return c;
}

// Head frame of the renderer: origin at the stereo centre, X right, Y down, Z forward.
struct TexturedPlane {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d u = Eigen::Vector3d::UnitX();  // in-plane unit axes (texture coordinates)
  Eigen::Vector3d v = Eigen::Vector3d::UnitY();
  double u_min = -1e9, u_max = 1e9, v_min = -1e9, v_max = 1e9;
  double scale_m = 0.04;  // texture feature size
  uint32_t seed = 1;
  double brightness = 0.5;
  double contrast = 0.7;
  bool plain = false;     // uniform brightness (a blank wall)
  bool vertical = false;  // counts as an obstacle surface for the range ground truth
};

struct Scene {
  std::vector<TexturedPlane> planes;
  double noise_sigma = 1.0;  // sensor noise, grey levels
  uint32_t noise_seed = 7;
};

struct RenderedPair {
  cv::Mat left, right;  // CV_8UC1
  cv::Mat depth_right;  // CV_64FC1, Z of the right camera's pixel centre ray, 0 = nothing
};

inline double lattice(int64_t i, int64_t j, uint32_t seed) {
  uint64_t h = static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull ^
               static_cast<uint64_t>(j) * 0xC2B2AE3D27D4EB4Full ^ (uint64_t{seed} << 32);
  h ^= h >> 33;
  h *= 0xFF51AFD7ED558CCDull;
  h ^= h >> 33;
  h *= 0xC4CEB9FE1A85EC53ull;
  h ^= h >> 33;
  return static_cast<double>(h & 0xFFFFFF) / static_cast<double>(0xFFFFFF);
}

// Smooth value noise in [0, 1] with feature size `scale`.
inline double value_noise(double s, double t, double scale, uint32_t seed) {
  const double x = s / scale, y = t / scale;
  const double fx = std::floor(x), fy = std::floor(y);
  const auto i = static_cast<int64_t>(fx), j = static_cast<int64_t>(fy);
  auto smooth = [](double a) { return a * a * (3.0 - 2.0 * a); };
  const double ax = smooth(x - fx), ay = smooth(y - fy);
  const double a = lattice(i, j, seed) * (1 - ax) + lattice(i + 1, j, seed) * ax;
  const double b = lattice(i, j + 1, seed) * (1 - ax) + lattice(i + 1, j + 1, seed) * ax;
  return a * (1 - ay) + b * ay;
}

inline double plane_texture(const TexturedPlane& p, double s, double t) {
  if (p.plain) return p.brightness;
  const double n = 0.65 * value_noise(s, t, p.scale_m, p.seed) +
                   0.35 * value_noise(s, t, p.scale_m * 0.5, p.seed + 101);
  return p.brightness + p.contrast * (n - 0.5) * 1.6;
}

// Nearest hit of a ray from `from` along `dir`: distance parameter and texture value.
inline bool cast(const Scene& scene, const Eigen::Vector3d& from, const Eigen::Vector3d& dir,
                 double& t_hit, double& value) {
  t_hit = std::numeric_limits<double>::infinity();
  for (const TexturedPlane& p : scene.planes) {
    const Eigen::Vector3d n = p.u.cross(p.v);
    const double denom = n.dot(dir);
    if (std::abs(denom) < 1e-12) continue;
    const double t = n.dot(p.origin - from) / denom;
    if (t <= 1e-6 || t >= t_hit) continue;
    const Eigen::Vector3d hit = from + t * dir - p.origin;
    const double s = hit.dot(p.u), w = hit.dot(p.v);
    if (s < p.u_min || s > p.u_max || w < p.v_min || w > p.v_max) continue;
    t_hit = t;
    value = plane_texture(p, s, w);
  }
  return std::isfinite(t_hit);
}

// Renders with 3x3 supersampling (so far textures do not alias) and Gaussian noise.
inline RenderedPair render(const Scene& scene, const CameraModel& cam) {
  RenderedPair out;
  out.left.create(cam.height, cam.width, CV_8UC1);
  out.right.create(cam.height, cam.width, CV_8UC1);
  out.depth_right = cv::Mat::zeros(cam.height, cam.width, CV_64FC1);
  std::mt19937 rng(scene.noise_seed);
  std::normal_distribution<double> noise(0.0, scene.noise_sigma);
  const double half = cam.baseline_m / 2.0;
  for (int side = 0; side < 2; ++side) {
    const Eigen::Vector3d centre(side == 0 ? -half : half, 0.0, 0.0);
    cv::Mat& image = side == 0 ? out.left : out.right;
    for (int y = 0; y < cam.height; ++y) {
      for (int x = 0; x < cam.width; ++x) {
        double sum = 0.0;
        for (int sy = -1; sy <= 1; ++sy) {
          for (int sx = -1; sx <= 1; ++sx) {
            const Eigen::Vector3d dir((x + sx / 3.0 - cam.cx_px) / cam.focal_px,
                                      (y + sy / 3.0 - cam.cy_px) / cam.focal_px, 1.0);
            double t = 0.0, value = 0.0;
            sum += cast(scene, centre, dir, t, value) ? value : 0.0;
          }
        }
        double grey = 255.0 * sum / 9.0;
        if (scene.noise_sigma > 0.0) grey += noise(rng);
        image.at<uint8_t>(y, x) = static_cast<uint8_t>(std::clamp(std::lround(grey), 0L, 255L));
        if (side == 1) {
          const Eigen::Vector3d dir((x - cam.cx_px) / cam.focal_px, (y - cam.cy_px) / cam.focal_px,
                                    1.0);
          double t = 0.0, value = 0.0;
          if (cast(scene, centre, dir, t, value))
            out.depth_right.at<double>(y, x) = t;  // dir.z = 1
        }
      }
    }
  }
  return out;
}

// A vertical textured wall from floor point (x0, z0) to (x1, z1) (head frame, m), from
// the floor (camera_height below the axis) up to wall_height.
inline TexturedPlane vertical_wall(double x0, double z0, double x1, double z1, double camera_height,
                                   double wall_height, uint32_t seed) {
  TexturedPlane p;
  p.origin = Eigen::Vector3d(x0, 0.0, z0);
  const Eigen::Vector3d along(x1 - x0, 0.0, z1 - z0);
  p.u = along.normalized();
  p.v = Eigen::Vector3d::UnitY();
  p.u_min = 0.0;
  p.u_max = along.norm();
  p.v_min = -(wall_height - camera_height);
  p.v_max = camera_height;
  p.seed = seed;
  p.vertical = true;
  return p;
}

inline TexturedPlane floor_plane(double camera_height, uint32_t seed) {
  TexturedPlane p;
  p.origin = Eigen::Vector3d(0.0, camera_height, 0.0);
  p.u = Eigen::Vector3d::UnitX();
  p.v = Eigen::Vector3d::UnitZ();
  p.seed = seed;
  p.brightness = 0.35;
  p.scale_m = 0.05;
  return p;
}

// Distances from the stereo centre to every vertical surface along the horizontal
// head-frame direction (x right, z forward).
inline std::vector<double> surface_ranges(const Scene& scene, const Eigen::Vector2d& direction_xz) {
  const Eigen::Vector3d dir(direction_xz.x(), 0.0, direction_xz.y());
  std::vector<double> out;
  for (const TexturedPlane& p : scene.planes) {
    if (!p.vertical) continue;
    const Eigen::Vector3d n = p.u.cross(p.v);
    const double denom = n.dot(dir);
    if (std::abs(denom) < 1e-12) continue;
    const double t = n.dot(p.origin) / denom;
    if (t <= 0.0) continue;
    const double s = (t * dir - p.origin).dot(p.u);
    if (s < p.u_min - 1e-9 || s > p.u_max + 1e-9) continue;
    out.push_back(t * dir.norm());
  }
  return out;
}

// True distance from the stereo centre to the nearest vertical surface along the
// horizontal head-frame direction (x right, z forward); infinity where none.
inline double true_range(const Scene& scene, const Eigen::Vector2d& direction_xz) {
  const Eigen::Vector3d dir(direction_xz.x(), 0.0, direction_xz.y());
  double best = std::numeric_limits<double>::infinity();
  for (const TexturedPlane& p : scene.planes) {
    if (!p.vertical) continue;
    const Eigen::Vector3d n = p.u.cross(p.v);
    const double denom = n.dot(dir);
    if (std::abs(denom) < 1e-12) continue;
    const double t = n.dot(p.origin) / denom;
    if (t <= 0.0) continue;
    const double s = (t * dir - p.origin).dot(p.u);
    if (s < p.u_min - 1e-9 || s > p.u_max + 1e-9) continue;
    best = std::min(best, t * dir.norm());
  }
  return best;
}

// A room seen from the head: a slanted back wall, side walls, a box or two in front,
// a textured floor; all placed from `seed` (seeds 1-2 tune nothing; 11-13 are "unseen").
inline Scene random_room(uint32_t seed, double camera_height) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene s;
  s.noise_seed = seed;
  const double back = 4.5 + 1.3 * u(rng);
  s.planes.push_back(vertical_wall(-4.0, back - 1.0 * u(rng), 4.0, back + 0.5 * u(rng),
                                   camera_height, 2.4, seed * 10 + 1));
  s.planes.push_back(
      vertical_wall(-1.8 - u(rng), 0.5, -1.8 - u(rng), 8.0, camera_height, 2.4, seed * 10 + 2));
  const int boxes = 1 + static_cast<int>(u(rng) * 2);
  for (int b = 0; b < boxes; ++b) {
    const double z = 1.2 + 2.5 * u(rng), x = -1.0 + 2.0 * u(rng), w = 0.4 + 0.6 * u(rng);
    s.planes.push_back(vertical_wall(x, z, x + w, z + 0.3 * (u(rng) - 0.5), camera_height,
                                     0.6 + 0.8 * u(rng), seed * 10 + 3 + static_cast<uint32_t>(b)));
  }
  s.planes.push_back(floor_plane(camera_height, seed * 10 + 9));
  for (auto& plane : s.planes) plane.contrast = 0.5;
  return s;
}

// Object points against the scene (stereo_pipeline_test, stereo_accuracy): each point
// within 3 sigma of, and within 20 cm of, the true surface along its bearing.
struct Accuracy {
  int points = 0;
  int within_3_sigma = 0;
  int beyond_20cm = 0;
  int non_finite = 0;
};

// Each object point against the true surface along its own bearing from the head centre.
inline Accuracy check_points(const StereoObservation& obs, const StereoParams& p,
                             const Scene& scene) {
  Accuracy a;
  const Eigen::Matrix2d to_head = Eigen::Rotation2Dd(-obs.pan_rad).toRotationMatrix();
  for (const ObjectPoint& o : obs.points) {
    a.non_finite += o.position.allFinite() && o.covariance.allFinite() ? 0 : 1;
    const Eigen::Vector2d head = to_head * (o.position - p.head_offset_m);
    const Eigen::Matrix2d cov = to_head * o.covariance * to_head.transpose();
    const double range = head.norm();
    const Eigen::Vector2d unit = head / range;
    // Renderer frame: x right (= -left), z forward. The point may lie on a surface the
    // head centre cannot see but the right camera can (beside a near edge): compare
    // with the surface along its bearing that is nearest to it.
    double truth = std::numeric_limits<double>::infinity();
    for (double r : surface_ranges(scene, Eigen::Vector2d(-unit.y(), unit.x()))) {
      if (std::abs(r - range) < std::abs(truth - range)) truth = r;
    }
    if (!std::isfinite(truth) || truth < 1.0 || truth > 6.0) continue;
    const double sigma = std::sqrt(unit.dot(cov * unit));
    ++a.points;
    a.within_3_sigma += std::abs(range - truth) <= 3.0 * sigma ? 1 : 0;
    a.beyond_20cm += std::abs(range - truth) > 0.2 ? 1 : 0;
  }
  return a;
}

}  // namespace scooter::estimation::testing
