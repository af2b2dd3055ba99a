// Column ray casting of the 2.5-D world into a rectified stereo pair (see renderer.hpp).
#include "sim/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>

namespace scooter::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kNoiseTableBits = 12;  // 4096 samples: the table stays in L1
constexpr int kNoisePerDraw = 64 / kNoiseTableBits;

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// A fixed light direction shades each surface by its orientation, so that box faces and
// wall corners differ in brightness as they do under room lights. Two-sided.
float orientation_shade(const Surface& s) {
  const Eigen::Vector2d e = (s.b - s.a).normalized();
  const Eigen::Vector2d light_dir(std::cos(0.6), std::sin(0.6));
  return static_cast<float>(0.8 + 0.2 * std::abs(cross(e, light_dir)));
}

}  // namespace

StereoRenderer::StereoRenderer(const World& world, Phase phase, const CameraModel& camera,
                               const RenderOptions& options)
    : world_(world),
      camera_(camera),
      options_(options),
      phase_(phase),
      light_(world.light_in(phase)),
      surfaces_(world.surfaces(phase)),
      noise_rng_(options.noise_seed) {
  if (camera_.width <= 0 || camera_.height <= 0 || camera_.focal_px <= 0.0 ||
      camera_.baseline_m <= 0.0 || camera_.camera_height_m <= 0.0) {
    throw std::runtime_error(
        "sim renderer: invalid camera model (expected width, height, focal_px, baseline_m and "
        "camera_height_m > 0)");
  }
  textures_.reserve(surfaces_.size());
  for (const Surface& s : surfaces_) {
    textures_.emplace_back(s.style, (s.b - s.a).norm(), s.height_m);
    shade_.push_back(orientation_shade(s));
  }
  hits_.resize(surfaces_.size());
  size_t texels = 0;
  for (const SurfaceTexture& t : textures_)
    texels = std::max(texels, static_cast<size_t>(t.level(0).cols));
  column_.resize(texels + 4);
  background_.resize(static_cast<size_t>(camera_.height));
  top_grey_.resize(surfaces_.size());
  background_right_.resize(static_cast<size_t>(camera_.height));
  transposed_.create(camera_.width, camera_.height, CV_8UC1);
  if (options_.noise_sigma > 0.0) {
    Rng table_rng(options_.noise_seed ^ 0xA5A5A5A5ull);
    noise_table_.resize(size_t{1} << kNoiseTableBits);
    // Gaussian samples normalised to exactly zero mean and unit spread, in sixteenths of
    // a grey level so that small sigmas keep their shape.
    std::vector<double> samples(noise_table_.size());
    double mean = 0.0;
    for (double& x : samples) mean += (x = table_rng.normal());
    mean /= static_cast<double>(samples.size());
    double var = 0.0;
    for (double& x : samples) var += (x - mean) * (x - mean);
    const double scale =
        16.0 * options_.noise_sigma / std::sqrt(var / static_cast<double>(samples.size()));
    for (size_t i = 0; i < samples.size(); ++i) {
      noise_table_[i] = static_cast<int16_t>(
          std::clamp(std::lround(scale * (samples[i] - mean)), -32000L, 32000L));
    }
  }
  update_background();
}

void StereoRenderer::set_phase(Phase phase) {
  phase_ = phase;
  for (Surface& s : surfaces_) {
    if (s.box < 0) continue;
    const Rectangle r = world_.box_rectangle(static_cast<size_t>(s.box), phase);
    s.a = r.corners[static_cast<size_t>(s.face)];
    s.b = r.corners[static_cast<size_t>((s.face + 1) % 4)];
  }
  set_light(world_.light_in(phase));
}

void StereoRenderer::set_light(double light) {
  light_ = light;
  update_background();
}

// Floor and ceiling: smooth shading by the distance at which a row meets them (brighter
// near the camera, like room lights overhead), no texture, so they add no false matches.
void StereoRenderer::update_background() {
  const double h = camera_.camera_height_m;
  const double ceiling = world_.wall_height_m - h;
  const auto fill = [&](std::vector<uint8_t>& bg, double cy) {
    for (int v = 0; v < camera_.height; ++v) {
      const double dv = v - cy;
      double g = 0.0;
      if (dv > 0.0) {
        const double z = h * camera_.focal_px / dv;
        g = world_.floor_brightness * (0.55 + 0.45 / (1.0 + (z / 5.0) * (z / 5.0)));
      } else {
        const double z = ceiling > 0.0 ? ceiling * camera_.focal_px / std::max(-dv, 1e-9) : kInf;
        g = world_.ceiling_brightness * (0.6 + 0.4 / (1.0 + (z / 6.0) * (z / 6.0)));
      }
      bg[static_cast<size_t>(v)] =
          static_cast<uint8_t>(std::lround(std::clamp(255.0 * g * light_, 0.0, 255.0)));
    }
  };
  for (size_t i = 0; i < surfaces_.size(); ++i) {
    const double g = 0.92 * surfaces_[i].style.brightness * light_;
    top_grey_[i] = static_cast<uint8_t>(std::lround(std::clamp(255.0 * g, 0.0, 255.0)));
  }
  fill(background_, camera_.cy_px);
  fill(background_right_, camera_.cy_px + options_.right_dy_px);
}

CameraPose StereoRenderer::camera_pose(const Pose2& robot, double pan_rad, Eye eye) const {
  const double c = std::cos(robot.theta);
  const double s = std::sin(robot.theta);
  const Eigen::Vector2d axis(robot.x + c * camera_.head_offset_x_m - s * camera_.head_offset_y_m,
                             robot.y + s * camera_.head_offset_x_m + c * camera_.head_offset_y_m);
  const double yaw = robot.theta + pan_rad;
  const Eigen::Vector2d left_dir(-std::sin(yaw), std::cos(yaw));
  const double side = eye == Eye::kLeft ? 0.5 : -0.5;
  CameraPose pose{axis + side * camera_.baseline_m * left_dir, yaw};
  if (eye == Eye::kRight) pose.yaw += options_.right_yaw_rad;
  return pose;
}

void StereoRenderer::render(const Pose2& robot, double pan_rad, cv::Mat& left, cv::Mat& right,
                            StereoTruth* truth) {
  if (truth != nullptr) {
    truth->left.resize(static_cast<size_t>(camera_.width));
    truth->right.resize(static_cast<size_t>(camera_.width));
  }
  left.create(camera_.height, camera_.width, CV_8UC1);
  right.create(camera_.height, camera_.width, CV_8UC1);
  render_eye(camera_pose(robot, pan_rad, Eye::kLeft), camera_.cy_px, background_, left,
             truth != nullptr ? &truth->left : nullptr);
  render_eye(camera_pose(robot, pan_rad, Eye::kRight), camera_.cy_px + options_.right_dy_px,
             background_right_, right, truth != nullptr ? &truth->right : nullptr);
  if (options_.noise_sigma > 0.0) {
    add_noise(left);
    add_noise(right);
  }
}

void StereoRenderer::render_eye(const CameraPose& pose, double cy, const std::vector<uint8_t>& bg,
                                cv::Mat& out, std::vector<ColumnTruth>* truth) {
  const int width = camera_.width;
  const int height = camera_.height;
  const double f = camera_.focal_px;
  const double h = camera_.camera_height_m;
  const Eigen::Vector2d fwd(std::cos(pose.yaw), std::sin(pose.yaw));
  const Eigen::Vector2d rightward(fwd.y(), -fwd.x());

  for (int u = 0; u < width; ++u) {
    // Ray through the centre of column u; its forward component is 1, so the ray
    // parameter at a hit is the depth along the optical axis.
    const Eigen::Vector2d d = fwd + ((u - camera_.cx_px) / f) * rightward;
    const double inv_norm = 1.0 / d.norm();
    size_t n = 0;
    for (size_t k = 0; k < surfaces_.size(); ++k) {
      const Surface& s = surfaces_[k];
      const Eigen::Vector2d e = s.b - s.a;
      const double denom = cross(d, e);
      if (std::abs(denom) < 1e-12) continue;
      const Eigen::Vector2d w = s.a - pose.position;
      const double t = cross(w, e) / denom;
      const double along = cross(w, d) / denom;
      if (t < options_.near_m || along < 0.0 || along > 1.0) continue;
      // Insertion into the depth-sorted hit list (a handful per column).
      size_t i = n++;
      const double len = e.norm();
      while (i > 0 && hits_[i - 1].depth > t) {
        hits_[i] = hits_[i - 1];
        --i;
      }
      hits_[i] = Hit{t, along * len, static_cast<int>(k)};
    }

    uint8_t* col = transposed_.ptr<uint8_t>(u);
    std::copy(bg.begin(), bg.end(), col);

    if (truth != nullptr) {
      (*truth)[static_cast<size_t>(u)] =
          n > 0 ? ColumnTruth{hits_[0].depth, hits_[0].surface, hits_[0].u_m}
                : ColumnTruth{kInf, -1, 0.0};
    }

    // Surfaces stand on the floor, so a nearer one covers rows from its top edge down to
    // below the floor line of every farther one: what stays visible of a farther
    // surface is the part above the lowest top edge seen so far (cover_top).
    int cover_top = height;
    for (size_t k = 0; k < n && cover_top > 0; ++k) {
      const Hit& hit = hits_[k];
      const Surface& s = surfaces_[static_cast<size_t>(hit.surface)];
      const double z = hit.depth;
      const double top = std::clamp(cy - (s.height_m - h) * f / z, -2.0, height + 2.0);
      const double bottom = std::clamp(cy + h * f / z, -2.0, height + 2.0);
      const int v_top = static_cast<int>(std::ceil(top));
      const int v_bottom = static_cast<int>(std::floor(bottom));
      const int lo = std::max(v_top, 0);
      const int hi = std::min({v_bottom, cover_top - 1, height - 1});
      const int face_cover = cover_top;
      cover_top = std::min(cover_top, v_top);
      if (s.box >= 0 && s.height_m < h) {
        // A box lower than the camera shows its top, between this face's top edge and
        // the top edge of the face where the ray leaves the box; plain, so no features.
        for (size_t j = k + 1; j < n; ++j) {
          if (surfaces_[static_cast<size_t>(hits_[j].surface)].box != s.box) continue;
          const int far_top = static_cast<int>(std::ceil(
              std::clamp(cy - (s.height_m - h) * f / hits_[j].depth, -2.0, height + 2.0)));
          const int t_hi = std::min({v_top - 1, face_cover - 1, height - 1});
          const uint8_t grey = top_grey_[static_cast<size_t>(hit.surface)];
          for (int v = std::max(far_top, 0); v <= t_hi; ++v) col[v] = grey;
          cover_top = std::min(cover_top, far_top);
          break;
        }
      }
      if (lo > hi) continue;

      // Mip level from the pixel footprint on the surface: vertical z/f, horizontal
      // stretched by the obliqueness of the ray (capped so detail is not blurred away).
      const SurfaceTexture& tex = textures_[static_cast<size_t>(hit.surface)];
      const Eigen::Vector2d e = (s.b - s.a).normalized();
      const double cos_incidence = std::abs(cross(d * inv_norm, e));
      const double fp_v = z / f;
      const double fp_h = fp_v / std::max(cos_incidence, 1e-3);
      const int level = tex.level_for(std::max(fp_v, std::min(fp_h, 2.0 * fp_v)));
      const cv::Mat& m = tex.level(level);
      const double texel = tex.texel_m() * std::ldexp(1.0, level);

      const double x = std::clamp(hit.u_m / texel, 0.0, m.rows - 1.0);
      const int i0 = std::min(static_cast<int>(x), std::max(m.rows - 2, 0));
      const int i1 = std::min(i0 + 1, m.rows - 1);
      // The texels this run reads are blended across u and lit once; each pixel then
      // interpolates between two of them in fixed point (8-bit weights: 1/256 texel).
      const int wx = static_cast<int>(std::lround(256.0 * std::clamp(x - i0, 0.0, 1.0)));
      const uint8_t* r0 = m.ptr<uint8_t>(i0);
      const uint8_t* r1 = m.ptr<uint8_t>(i1);
      const int jlast = m.cols - 1;
      const double gain = light_ * static_cast<double>(shade_[static_cast<size_t>(hit.surface)]);
      const auto gain_q8 = static_cast<int32_t>(std::lround(gain * 256.0));
      const double dy = -z / (f * texel);
      const double y0 = (h + (cy - lo) * z / f) / texel;
      const double y_end = y0 + dy * (hi - lo);
      const double y_min = std::min(y0, y_end) - 0.02;  // margin for fixed-point drift
      const double y_max = std::max(y0, y_end) + 0.02;
      const int j_lo = std::clamp(static_cast<int>(std::floor(y_min)), 0, jlast);
      const int j_hi = std::clamp(static_cast<int>(std::floor(y_max)) + 1, 0, jlast);
      int32_t* t = column_.data();
      for (int j = j_lo; j <= j_hi; ++j) {
        t[j - j_lo] = ((r0[j] * (256 - wx) + r1[j] * wx) * gain_q8) >> 8;
      }
      const int n_t = j_hi - j_lo;
      t[n_t + 1] = t[n_t];
      if (y_min >= 0.0 && y_max <= jlast) {
        auto y_fx = static_cast<int64_t>((y0 - j_lo) * 65536.0);
        const auto dy_fx = static_cast<int64_t>(dy * 65536.0);
        for (int v = lo; v <= hi; ++v, y_fx += dy_fx) {
          const auto ti = static_cast<int>(y_fx >> 16);
          const auto wy = static_cast<int32_t>((y_fx >> 8) & 0xFF);
          const int32_t c = t[ti] * 256 + (t[ti + 1] - t[ti]) * wy;
          col[v] = static_cast<uint8_t>(std::min((c + 32768) >> 16, 255));
        }
      } else {
        // Rows whose sample falls off the texture (rounding at its edges) are clamped.
        for (int v = lo; v <= hi; ++v) {
          const double yc =
              std::clamp(y0 + dy * (v - lo), static_cast<double>(j_lo), static_cast<double>(j_hi));
          const int ti = std::min(static_cast<int>(yc) - j_lo, n_t);
          const auto wy = static_cast<int32_t>(256.0 * (yc - j_lo - ti));
          const int32_t c = t[ti] * 256 + (t[ti + 1] - t[ti]) * wy;
          col[v] = static_cast<uint8_t>(std::min((c + 32768) >> 16, 255));
        }
      }
    }
  }
  cv::transpose(transposed_, out);
}

void StereoRenderer::add_noise(cv::Mat& image) {
  constexpr uint64_t kMask = (uint64_t{1} << kNoiseTableBits) - 1;
  const int16_t* table = noise_table_.data();
  for (int r = 0; r < image.rows; ++r) {
    uint8_t* p = image.ptr<uint8_t>(r);
    const int cols = image.cols;
    int c = 0;
    for (; c + kNoisePerDraw <= cols; c += kNoisePerDraw) {
      uint64_t bits = noise_rng_.next();
      for (int k = 0; k < kNoisePerDraw; ++k, bits >>= kNoiseTableBits) {
        const int value = 16 * p[c + k] + table[bits & kMask] + 8;
        p[c + k] = static_cast<uint8_t>(std::clamp(value >> 4, 0, 255));
      }
    }
    uint64_t bits = noise_rng_.next();
    for (; c < cols; ++c, bits >>= kNoiseTableBits) {
      const int value = 16 * p[c] + table[bits & kMask] + 8;
      p[c] = static_cast<uint8_t>(std::clamp(value >> 4, 0, 255));
    }
  }
}

}  // namespace scooter::sim
