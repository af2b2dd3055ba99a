// Occupancy from the map's uncertainty ellipses and the distance transform behind the
// inflation (Kidono, Miura, Shirai 2002, section 3.1).
#include "planning/grid_map.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace scooter::planning {
namespace {

// Felzenszwalb-Huttenlocher: squared distance transform of the sampled function f (0 at
// occupied cells, kFar elsewhere) along one line, into d; v and z are scratch (n, n + 1).
// kFar is finite so that the parabola intersections stay exact in double precision.
constexpr double kFar = 1e12;

void edt_1d(const double* f, int n, double* d, int* v, double* z) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int k = 0;
  v[0] = 0;
  z[0] = -kInf;
  z[1] = kInf;
  for (int q = 1; q < n; ++q) {
    double s = 0.0;
    for (;;) {
      const int p = v[k];
      s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
      if (s > z[k]) break;  // z[0] = -inf ends the loop at k = 0
      --k;
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const double dq = q - v[k];
    d[q] = dq * dq + f[v[k]];
  }
}

// Minimum of the quadratic form A (symmetric, PD) of x - m over the square [lo, hi]: at m
// when inside, else on an edge, where it is a 1-D quadratic minimised by clamping.
double min_quadratic_over_box(const Eigen::Matrix2d& a, const Eigen::Vector2d& m,
                              const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  if (m.x() >= lo.x() && m.x() <= hi.x() && m.y() >= lo.y() && m.y() <= hi.y()) return 0.0;
  const double axx = a(0, 0), axy = a(0, 1), ayy = a(1, 1);
  auto q = [&](double dx, double dy) {
    return axx * dx * dx + 2.0 * axy * dx * dy + ayy * dy * dy;
  };
  double best = std::numeric_limits<double>::infinity();
  for (double xe : {lo.x(), hi.x()}) {
    const double dx = xe - m.x();
    const double dy = std::clamp(-axy * dx / ayy, lo.y() - m.y(), hi.y() - m.y());
    best = std::min(best, q(dx, dy));
  }
  for (double ye : {lo.y(), hi.y()}) {
    const double dy = ye - m.y();
    const double dx = std::clamp(-axy * dy / axx, lo.x() - m.x(), hi.x() - m.x());
    best = std::min(best, q(dx, dy));
  }
  return best;
}

bool finite_positive(double v) {
  return std::isfinite(v) && v > 0.0;
}

}  // namespace

const char* grid_error_name(GridError error) {
  switch (error) {
    case GridError::kNone:
      return "none";
    case GridError::kBadParams:
      return "bad_params";
    case GridError::kEmptyMap:
      return "empty_map";
    case GridError::kNotFinite:
      return "not_finite";
    case GridError::kTooLarge:
      return "too_large";
  }
  return "unknown";
}

GridMap::GridMap(const Eigen::Vector2d& origin, int nx, int ny, const GridParams& params)
    : params_(params),
      origin_(origin),
      nx_(std::max(1, nx)),
      ny_(std::max(1, ny)),
      res_(params.resolution_m),
      inflation_(params.inflation_m()),
      occupied_(static_cast<std::size_t>(nx_) * ny_, 0),
      distance_(static_cast<std::size_t>(nx_) * ny_, 0.0f) {}

void GridMap::mark_cell(int ix, int iy) {
  if (in_grid(ix, iy)) occupied_[index(ix, iy)] = 1;
}

void GridMap::clear_cell(int ix, int iy) {
  if (in_grid(ix, iy)) occupied_[index(ix, iy)] = 0;
}

bool GridMap::mark_ellipse(const Eigen::Vector2d& mean, const Eigen::Matrix2d& cov) {
  if (!mean.allFinite() || !cov.allFinite()) return false;
  const double det = cov(0, 0) * cov(1, 1) - cov(0, 1) * cov(1, 0);
  if (!(cov(0, 0) > 0.0) || !(det > 0.0)) return false;
  const Eigen::Matrix2d a = cov.inverse();
  const double k2 = params_.sigma_scale * params_.sigma_scale;
  const double hx = params_.sigma_scale * std::sqrt(cov(0, 0));
  const double hy = params_.sigma_scale * std::sqrt(cov(1, 1));
  const int x0 = std::max(0, cell_x(mean.x() - hx)), x1 = std::min(nx_ - 1, cell_x(mean.x() + hx));
  const int y0 = std::max(0, cell_y(mean.y() - hy)), y1 = std::min(ny_ - 1, cell_y(mean.y() + hy));
  for (int iy = y0; iy <= y1; ++iy) {
    for (int ix = x0; ix <= x1; ++ix) {
      const Eigen::Vector2d lo = origin_ + Eigen::Vector2d(ix, iy) * res_;
      const Eigen::Vector2d hi = lo + Eigen::Vector2d(res_, res_);
      if (min_quadratic_over_box(a, mean, lo, hi) <= k2) occupied_[index(ix, iy)] = 1;
    }
  }
  return true;
}

void GridMap::finish() {
  const int n = std::max(nx_, ny_);
  std::vector<double> f(n), d(n), z(n + 1), column(static_cast<std::size_t>(nx_) * ny_);
  std::vector<int> v(n);
  // Along x in each row, then along y in each column.
  for (int iy = 0; iy < ny_; ++iy) {
    for (int ix = 0; ix < nx_; ++ix) f[ix] = occupied_[index(ix, iy)] ? 0.0 : kFar;
    edt_1d(f.data(), nx_, d.data(), v.data(), z.data());
    for (int ix = 0; ix < nx_; ++ix) column[index(ix, iy)] = d[ix];
  }
  for (int ix = 0; ix < nx_; ++ix) {
    for (int iy = 0; iy < ny_; ++iy) f[iy] = column[index(ix, iy)];
    edt_1d(f.data(), ny_, d.data(), v.data(), z.data());
    for (int iy = 0; iy < ny_; ++iy) {
      // The ring of cells just outside the grid counts as occupied.
      const double border = std::min({ix + 1, nx_ - ix, iy + 1, ny_ - iy});
      distance_[index(ix, iy)] =
          static_cast<float>(std::sqrt(std::min(d[iy], border * border)) * res_);
    }
  }
}

std::size_t GridMap::occupied_count() const {
  return static_cast<std::size_t>(std::count(occupied_.begin(), occupied_.end(), uint8_t{1}));
}

GridMap::Build GridMap::from_map(const estimation::ObjectMap& map, const GridParams& params,
                                 std::span<const Eigen::Vector2d> include) {
  Build out;
  auto fail = [&](GridError e, const std::string& msg) {
    out.error = e;
    out.message = "planning grid: " + msg;
    return out;
  };
  if (!finite_positive(params.resolution_m) || params.resolution_m > 1.0) {
    return fail(GridError::kBadParams,
                "resolution_m must be in (0, 1] m, got " + std::to_string(params.resolution_m));
  }
  if (!(params.margin_m >= 0.0) || !std::isfinite(params.margin_m)) {
    return fail(GridError::kBadParams,
                "margin_m must be >= 0 m, got " + std::to_string(params.margin_m));
  }
  if (!finite_positive(params.sigma_scale)) {
    return fail(GridError::kBadParams,
                "sigma_scale must be > 0, got " + std::to_string(params.sigma_scale));
  }
  if (!finite_positive(params.robot_width_m) || !(params.motion_error_m >= 0.0) ||
      !std::isfinite(params.motion_error_m)) {
    return fail(GridError::kBadParams, "robot_width_m must be > 0 and motion_error_m >= 0, got " +
                                           std::to_string(params.robot_width_m) + " and " +
                                           std::to_string(params.motion_error_m));
  }
  if (map.size() == 0) return fail(GridError::kEmptyMap, "the map has no object points");
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  std::size_t bad = 0;
  map.for_each([&](estimation::PointId, const estimation::MapPoint& p) {
    if (!p.position.allFinite() || !p.covariance.allFinite()) {
      ++bad;
      return;
    }
    const Eigen::Vector2d half(params.sigma_scale * std::sqrt(std::max(0.0, p.covariance(0, 0))),
                               params.sigma_scale * std::sqrt(std::max(0.0, p.covariance(1, 1))));
    lo = lo.cwiseMin(p.position - half);
    hi = hi.cwiseMax(p.position + half);
  });
  if (bad > 0) {
    return fail(GridError::kNotFinite, std::to_string(bad) +
                                           " object point(s) with a position or covariance that is "
                                           "not finite");
  }
  for (const Eigen::Vector2d& p : include) {
    if (!p.allFinite()) continue;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo -= Eigen::Vector2d::Constant(params.margin_m);
  hi += Eigen::Vector2d::Constant(params.margin_m);
  const double nxd = std::ceil((hi.x() - lo.x()) / params.resolution_m);
  const double nyd = std::ceil((hi.y() - lo.y()) / params.resolution_m);
  if (!(nxd * nyd <= static_cast<double>(params.max_cells))) {
    std::ostringstream msg;
    msg << "the map spans " << (hi.x() - lo.x()) << " x " << (hi.y() - lo.y()) << " m, "
        << nxd * nyd << " cells at " << params.resolution_m << " m; at most " << params.max_cells
        << " cells expected";
    return fail(GridError::kTooLarge, msg.str());
  }
  GridMap grid(lo, static_cast<int>(nxd), static_cast<int>(nyd), params);
  std::size_t rejected = 0;
  map.for_each([&](estimation::PointId, const estimation::MapPoint& p) {
    if (!grid.mark_ellipse(p.position, p.covariance)) ++rejected;
  });
  if (rejected > 0) {
    return fail(GridError::kNotFinite, std::to_string(rejected) +
                                           " object point(s) with a covariance that is not "
                                           "positive definite");
  }
  grid.finish();
  out.grid = std::move(grid);
  return out;
}

}  // namespace scooter::planning
