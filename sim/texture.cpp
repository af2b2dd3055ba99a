// Procedural textures (noise, stripes, bricks, checker, plain, posters) and their mip
// pyramids; see texture.hpp. Every pattern is a pure function of the seed and the surface
// coordinates, so a surface looks the same from any pose and in every run.
#include "sim/texture.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "sim/random.hpp"

namespace scooter::sim {
namespace {

constexpr int kMaxTexels = 4096;  // along u; longer walls get coarser texels

double smooth(double t) {
  return t * t * (3.0 - 2.0 * t);
}

// Value noise in [-1, 1] with lattice spacing `cell` (m).
double value_noise(uint64_t seed, double u, double v, double cell) {
  const double x = u / cell;
  const double y = v / cell;
  const double fx = std::floor(x);
  const double fy = std::floor(y);
  const auto ix = static_cast<int64_t>(fx);
  const auto iy = static_cast<int64_t>(fy);
  const double tx = smooth(x - fx);
  const double ty = smooth(y - fy);
  const double a = hash01(seed, ix, iy);
  const double b = hash01(seed, ix + 1, iy);
  const double c = hash01(seed, ix, iy + 1);
  const double d = hash01(seed, ix + 1, iy + 1);
  const double top = a + (b - a) * tx;
  const double bottom = c + (d - c) * tx;
  return 2.0 * (top + (bottom - top) * ty) - 1.0;
}

double fractal_noise(uint64_t seed, double u, double v, double scale) {
  return 0.6 * value_noise(seed, u, v, scale) + 0.3 * value_noise(seed + 17, u, v, 0.5 * scale) +
         0.2 * value_noise(seed + 31, u, v, 0.25 * scale);
}

// Fine grain at texel level: gives stereo matching something to hold on to.
double grain(uint64_t seed, int64_t i, int64_t j) {
  return 2.0 * hash01(seed + 7, i, j) - 1.0;
}

// Breaks [0, length) into cells of random width in [lo, hi] * scale; returns the cell
// boundaries (for stripes and bricks with irregular vertical joints).
std::vector<double> random_cells(uint64_t seed, double length, double lo, double hi) {
  std::vector<double> edges{0.0};
  int64_t k = 0;
  while (edges.back() < length) {
    edges.push_back(edges.back() + lo + (hi - lo) * hash01(seed, k++, 99));
  }
  return edges;
}

size_t cell_index(const std::vector<double>& edges, double u) {
  const auto it = std::upper_bound(edges.begin(), edges.end(), u);
  return static_cast<size_t>(std::max<std::ptrdiff_t>(0, it - edges.begin() - 1));
}

struct Poster {
  double u0, u1, v0, v1, level;
  uint64_t seed;
};

}  // namespace

SurfaceTexture::SurfaceTexture(const SurfaceStyle& style, double length_m, double height_m) {
  texel_m_ = std::clamp(style.scale_m / 4.0, 0.004, 0.01);
  texel_m_ = std::max(texel_m_, length_m / kMaxTexels);
  const int nu = static_cast<int>(std::ceil(length_m / texel_m_)) + 1;
  const int nv = static_cast<int>(std::ceil(height_m / texel_m_)) + 1;
  const double s = style.scale_m;
  const uint64_t seed = mix64(style.seed * 0x632BE59BD9B4E019ull + 12345);

  std::vector<double> cells;
  std::vector<Poster> posters;
  if (style.texture == Texture::kStripes)
    cells = random_cells(seed, length_m + s, 0.5 * s, 2.0 * s);
  if (style.texture == Texture::kPosters) {
    // Posters of 0.4-1.0 m width, spaced along the wall, hung between 0.7 m and 2.0 m.
    double u = 0.2 + 0.6 * hash01(seed, 1, 1);
    int64_t k = 0;
    while (u < length_m - 0.3) {
      Poster p{};
      const double w = 0.4 + 0.6 * hash01(seed, k, 2);
      const double h = 0.5 + 0.5 * hash01(seed, k, 3);
      p.u0 = u;
      p.u1 = std::min(u + w, length_m - 0.05);
      p.v0 = std::min(0.7 + 0.5 * hash01(seed, k, 4), std::max(0.0, height_m - h - 0.05));
      p.v1 = std::min(p.v0 + h, height_m);
      p.level = hash01(seed, k, 5) > 0.5 ? 0.9 : -0.8;
      p.seed = seed + static_cast<uint64_t>(k) * 101;
      posters.push_back(p);
      u = p.u1 + 0.3 + 0.9 * hash01(seed, k, 6);
      ++k;
    }
  }

  cv::Mat base(nu, nv, CV_8UC1);
  for (int i = 0; i < nu; ++i) {
    auto* row = base.ptr<uint8_t>(i);
    const double u = i * texel_m_;
    for (int j = 0; j < nv; ++j) {
      const double v = j * texel_m_;
      double p = 0.0;  // pattern in about [-1, 1]
      switch (style.texture) {
        case Texture::kNoise:
          p = 1.4 * fractal_noise(seed, u, v, s) + 0.25 * grain(seed, i, j);
          break;
        case Texture::kStripes: {
          const size_t c = cell_index(cells, u);
          p = 2.0 * hash01(seed, static_cast<int64_t>(c), 5) - 1.0 + 0.15 * grain(seed, i, j);
          break;
        }
        case Texture::kBricks: {
          // Courses of height s, bricks 2.5 s long, every other course offset by half.
          const double bh = s;
          const double bw = 2.5 * s;
          const double mortar = 0.12 * s;
          const auto course = static_cast<int64_t>(std::floor(v / bh));
          const double uu = u + ((course & 1) != 0 ? 0.5 * bw : 0.0);
          const auto brick = static_cast<int64_t>(std::floor(uu / bw));
          const double bu = uu - static_cast<double>(brick) * bw;
          const double bv = v - static_cast<double>(course) * bh;
          if (bu < mortar || bv < mortar) {
            p = -1.0 + 0.1 * grain(seed, i, j);
          } else {
            p = 1.2 * hash01(seed, brick, course) - 0.1 + 0.2 * grain(seed, i, j);
          }
          break;
        }
        case Texture::kChecker: {
          const auto a = static_cast<int64_t>(std::floor(u / s));
          const auto b = static_cast<int64_t>(std::floor(v / s));
          p = (((a + b) & 1) != 0 ? 0.9 : -0.9) + 0.1 * grain(seed, i, j);
          break;
        }
        case Texture::kPlain:
          p = 0.06 * grain(seed, i, j) + 0.1 * value_noise(seed, u, v, 0.5);
          break;
        case Texture::kPosters: {
          p = 0.25 * fractal_noise(seed, u, v, 4.0 * s) + 0.08 * grain(seed, i, j);
          for (const Poster& poster : posters) {
            if (u >= poster.u0 && u < poster.u1 && v >= poster.v0 && v < poster.v1) {
              p = 0.5 * poster.level + 0.9 * fractal_noise(poster.seed, u, v, 2.0 * s);
              break;
            }
          }
          break;
        }
      }
      const double g = style.brightness + 0.5 * style.contrast * p;
      row[j] = static_cast<uint8_t>(std::lround(255.0 * std::clamp(g, 0.0, 1.0)));
    }
  }

  levels_.push_back(base);
  while (levels_.back().rows >= 4 && levels_.back().cols >= 4 && levels_.size() < 10) {
    cv::Mat next;
    cv::pyrDown(levels_.back(), next);
    levels_.push_back(next);
  }
}

int SurfaceTexture::level_for(double footprint_m) const {
  const double ratio = footprint_m / texel_m_;
  if (ratio <= 1.0) return 0;
  const int l = static_cast<int>(std::log2(ratio));
  return std::min(l, levels() - 1);
}

double SurfaceTexture::sample(double u_m, double v_m, int l) const {
  const cv::Mat& t = level(l);
  const double texel = texel_m_ * std::ldexp(1.0, l);
  const double x = std::clamp(u_m / texel, 0.0, t.rows - 1.0);
  const double y = std::clamp(v_m / texel, 0.0, t.cols - 1.0);
  const int i0 = std::min(static_cast<int>(x), t.rows - 2 < 0 ? 0 : t.rows - 2);
  const int j0 = std::min(static_cast<int>(y), t.cols - 2 < 0 ? 0 : t.cols - 2);
  const int i1 = std::min(i0 + 1, t.rows - 1);
  const int j1 = std::min(j0 + 1, t.cols - 1);
  const double wx = x - i0;
  const double wy = y - j0;
  const auto at = [&](int i, int j) { return static_cast<double>(t.at<uint8_t>(i, j)); };
  return (1 - wx) * ((1 - wy) * at(i0, j0) + wy * at(i0, j1)) +
         wx * ((1 - wy) * at(i1, j0) + wy * at(i1, j1));
}

}  // namespace scooter::sim
