// Reference planes from the object map (issue 9 item 1).
//
// Method: deterministic sequential line extraction with weighted total least squares.
//  1. The verified map points (finite, positive-definite covariance) go into a grid hash.
//  2. Candidate lines: up to max_candidates evenly spaced points, each with the principal
//     direction of its neighbours within pca_radius_m (local PCA).
//  3. Each candidate is grown along its line from its seed: points within inlier_band_m of
//     the line are taken while the next one lies within max_gap_m beyond the current end
//     (a gap ends the segment, so collinear surfaces apart are separate planes).
//  4. Candidates are taken longest first; each is grown again on the points still free,
//     refitted by weighted total least squares (weight = 1 / the point's variance across
//     the line) and regrown on the refit line, twice; a run of at least min_points over at
//     least min_width_m becomes a plane and its points are used up. This is split-and-merge
//     in effect: a corner splits where the band ends, a gap where the run stops.
//  5. Endpoints m1, m2 are the extreme inliers projected onto the line. Their covariance:
//     across the line, the fit's offset and angle variances at that distance from the
//     centroid plus the fit's RMS squared; along it, the extreme point's own variance plus
//     spacing^2 / 3 (the true end lies up to one point spacing beyond the last point).
#include "estimation/reference_planes.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace scooter::estimation {
namespace {

template <typename T>
void require(bool ok, const char* field, T value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "reference plane parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

bool usable_point(const MapPoint& p) {
  if (!p.position.allFinite() || !p.covariance.allFinite()) return false;
  const Eigen::Matrix2d& c = p.covariance;
  return c(0, 0) > 0.0 && c(1, 1) > 0.0 && c(0, 0) * c(1, 1) - c(0, 1) * c(1, 0) > 0.0;
}

// Points in a uniform grid, for neighbourhood queries at set-up.
class Grid {
 public:
  Grid(std::span<const MapPoint> points, double cell) : points_(points), inv_cell_(1.0 / cell) {
    for (size_t i = 0; i < points.size(); ++i) cells_[key(points[i].position)].push_back(i);
  }
  template <class Fn>
  void for_each_near(const Eigen::Vector2d& centre, double radius, Fn&& fn) const {
    const int64_t x0 = coord(centre.x() - radius), x1 = coord(centre.x() + radius);
    const int64_t y0 = coord(centre.y() - radius), y1 = coord(centre.y() + radius);
    for (int64_t x = x0; x <= x1; ++x) {
      for (int64_t y = y0; y <= y1; ++y) {
        const auto it = cells_.find(pack(x, y));
        if (it == cells_.end()) continue;
        for (size_t i : it->second) {
          if ((points_[i].position - centre).squaredNorm() <= radius * radius) fn(i);
        }
      }
    }
  }

 private:
  int64_t coord(double v) const { return static_cast<int64_t>(std::floor(v * inv_cell_)); }
  static int64_t pack(int64_t x, int64_t y) { return (x << 32) ^ (y & 0xffffffff); }
  int64_t key(const Eigen::Vector2d& p) const { return pack(coord(p.x()), coord(p.y())); }

  std::span<const MapPoint> points_;
  double inv_cell_;
  std::unordered_map<int64_t, std::vector<size_t>> cells_;
};

struct Line {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();
  Eigen::Vector2d normal() const { return {-direction.y(), direction.x()}; }
};

class Extractor {
 public:
  Extractor(std::span<const MapPoint> points, const ReferencePlaneParams& params)
      : points_(points),
        params_(params),
        grid_(points, std::max(params.pca_radius_m, params.max_gap_m)),
        owner_(points.size(), -1) {}

  std::vector<ReferencePlane> run() {
    std::vector<ReferencePlane> planes;
    if (points_.empty()) return planes;
    struct Candidate {
      Line line;
      size_t seed;
      size_t support;
    };
    std::vector<Candidate> candidates;
    const size_t stride =
        std::max<size_t>(1, points_.size() / static_cast<size_t>(params_.max_candidates));
    for (size_t i = 0; i < points_.size(); i += stride) {
      Line line;
      if (!local_line(i, line)) continue;
      candidates.push_back({line, i, grow(line, i).size()});
    }
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const Candidate& a, const Candidate& b) { return a.support > b.support; });
    for (const Candidate& c : candidates) {
      if (static_cast<int>(planes.size()) >= params_.max_planes) break;
      if (owner_[c.seed] >= 0 || c.support < static_cast<size_t>(params_.min_points)) continue;
      Line line = c.line;
      std::vector<size_t> run = grow(line, c.seed);
      for (int iteration = 0; iteration < 2 && run.size() >= 2; ++iteration) {
        line = fit(run);
        run = grow(line, c.seed);
      }
      if (run.size() < static_cast<size_t>(params_.min_points)) continue;
      line = fit(run);
      ReferencePlane plane = make_plane(line, run);
      if (plane.width_m() < params_.min_width_m) continue;
      const int id = static_cast<int>(planes.size());
      for (size_t i : run) owner_[i] = id;
      planes.push_back(plane);
    }
    for (size_t k = 0; k < planes.size(); ++k) mark_blocked(planes[k], static_cast<int>(k));
    return planes;
  }

 private:
  double across_variance(size_t i, const Eigen::Vector2d& n) const {
    return std::max(n.dot(points_[i].covariance * n), 1e-12);
  }

  bool local_line(size_t seed, Line& line) const {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
    int n = 0;
    grid_.for_each_near(points_[seed].position, params_.pca_radius_m, [&](size_t i) {
      sum += points_[i].position;
      scatter += points_[i].position * points_[i].position.transpose();
      ++n;
    });
    if (n < 3) return false;
    const Eigen::Vector2d mean = sum / n;
    const Eigen::Matrix2d cov = scatter / n - mean * mean.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    line.centre = mean;
    line.direction = eig.eigenvectors().col(1).normalized();
    return line.direction.allFinite();
  }

  // Points of the run through `seed` along `line` (free points only), in order along it.
  std::vector<size_t> grow(const Line& line, size_t seed) const {
    const Eigen::Vector2d n = line.normal();
    const double band = params_.inlier_band_m;
    const double gap = params_.max_gap_m;
    auto along = [&](size_t i) { return line.direction.dot(points_[i].position - line.centre); };
    auto inlier = [&](size_t i) {
      return owner_[i] < 0 && std::abs(n.dot(points_[i].position - line.centre)) <= band;
    };
    std::vector<std::pair<double, size_t>> taken;
    const double s_seed = along(seed);
    double hi = s_seed, lo = s_seed;
    // Everything within `gap` of the seed's projection, then extend either way.
    for (int side : {+1, -1}) {
      double end = s_seed;
      for (;;) {
        const Eigen::Vector2d at = line.centre + end * line.direction;
        double next = end;
        grid_.for_each_near(at, gap, [&](size_t i) {
          if (!inlier(i)) return;
          const double s = along(i);
          if (side > 0 ? (s > next) : (s < next)) next = s;
        });
        if (next == end) break;
        end = next;
      }
      (side > 0 ? hi : lo) = end;
    }
    // Collect the inliers in [lo, hi] along the band (walk in steps of the gap).
    for (double s = lo; s <= hi + gap; s += gap) {
      const Eigen::Vector2d at = line.centre + s * line.direction;
      grid_.for_each_near(at, gap + band, [&](size_t i) {
        if (!inlier(i)) return;
        const double si = along(i);
        if (si >= s - 0.5 * gap && si < s + 0.5 * gap && si >= lo && si <= hi)
          taken.emplace_back(si, i);
      });
    }
    std::sort(taken.begin(), taken.end());
    taken.erase(std::unique(taken.begin(), taken.end()), taken.end());
    std::vector<size_t> run;
    run.reserve(taken.size());
    for (const auto& [s, i] : taken) run.push_back(i);
    return run;
  }

  // Weighted total least squares: weights 1 / variance across the current direction.
  Line fit(const std::vector<size_t>& run) const {
    Line line;
    Eigen::Vector2d n0 = Eigen::Vector2d::UnitY();
    // First guess of the normal from the unweighted scatter.
    {
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (size_t i : run) mean += points_[i].position;
      mean /= static_cast<double>(run.size());
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      for (size_t i : run) {
        const Eigen::Vector2d d = points_[i].position - mean;
        cov += d * d.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
      n0 = eig.eigenvectors().col(0);
    }
    for (int iteration = 0; iteration < 2; ++iteration) {
      double w_sum = 0.0;
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (size_t i : run) {
        const double w = 1.0 / across_variance(i, n0);
        w_sum += w;
        mean += w * points_[i].position;
      }
      mean /= w_sum;
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      for (size_t i : run) {
        const double w = 1.0 / across_variance(i, n0);
        const Eigen::Vector2d d = points_[i].position - mean;
        cov += w * d * d.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
      line.centre = mean;
      line.direction = eig.eigenvectors().col(1).normalized();
      n0 = line.normal();
    }
    return line;
  }

  ReferencePlane make_plane(const Line& line, const std::vector<size_t>& run) const {
    const Eigen::Vector2d n = line.normal();
    const Eigen::Vector2d& t = line.direction;
    double w_sum = 0.0, ws_sum = 0.0, wss_sum = 0.0, sq_sum = 0.0;
    double s_min = INFINITY, s_max = -INFINITY;
    size_t i_min = run.front(), i_max = run.front();
    for (size_t i : run) {
      const double w = 1.0 / across_variance(i, n);
      const double s = t.dot(points_[i].position - line.centre);
      const double r = n.dot(points_[i].position - line.centre);
      w_sum += w;
      ws_sum += w * s;
      wss_sum += w * s * s;
      sq_sum += r * r;
      if (s < s_min) s_min = s, i_min = i;
      if (s > s_max) s_max = s, i_max = i;
    }
    // The centre is the weighted mean (ws_sum ~ 0); offset and angle variances of the fit.
    const double offset_var = 1.0 / w_sum;
    const double angle_var = 1.0 / std::max(wss_sum - ws_sum * ws_sum / w_sum, 1e-12);
    const double spacing = (s_max - s_min) / std::max<double>(1.0, run.size() - 1.0);
    const double rms = std::sqrt(sq_sum / static_cast<double>(run.size()));
    auto edge = [&](double s, size_t i) {
      BoundaryEdge e;
      e.position = line.centre + s * t;
      // The map points' own scatter about the line does not average out over them (their
      // errors are correlated along a surface): the fit is good to its RMS at best.
      const double across = offset_var + s * s * angle_var + rms * rms;
      const double along = t.dot(points_[i].covariance * t) + spacing * spacing / 3.0;
      e.covariance = along * t * t.transpose() + across * n * n.transpose();
      return e;
    };
    ReferencePlane plane;
    plane.m1 = edge(s_min, i_min);
    plane.m2 = edge(s_max, i_max);
    plane.normal = n;
    plane.points = static_cast<int>(run.size());
    plane.rms_m = rms;
    return plane;
  }

  void mark_blocked(ReferencePlane& plane, int id) const {
    for (BoundaryEdge* e : {&plane.m1, &plane.m2}) {
      grid_.for_each_near(e->position, params_.edge_clearance_m, [&](size_t i) {
        if (owner_[i] == id) return;
        const double r = plane.normal.dot(points_[i].position - e->position);
        if (r > params_.inlier_band_m) e->blocked_positive = true;
        if (r < -params_.inlier_band_m) e->blocked_negative = true;
      });
    }
  }

  std::span<const MapPoint> points_;
  ReferencePlaneParams params_;
  Grid grid_;
  std::vector<int> owner_;  // plane id of a used point, -1 = free
};

}  // namespace

void ReferencePlaneParams::validate() const {
  require(std::isfinite(inlier_band_m) && inlier_band_m > 0.0 && inlier_band_m <= 1.0,
          "inlier_band_m", inlier_band_m, "(0, 1] m");
  require(std::isfinite(max_gap_m) && max_gap_m > 0.0 && max_gap_m <= 10.0, "max_gap_m", max_gap_m,
          "(0, 10] m");
  require(min_points >= 3 && min_points <= 1000000, "min_points", min_points, "3..1000000");
  require(std::isfinite(min_width_m) && min_width_m >= 0.0 && min_width_m <= 100.0, "min_width_m",
          min_width_m, "0..100 m");
  require(std::isfinite(pca_radius_m) && pca_radius_m > 0.0 && pca_radius_m <= 10.0, "pca_radius_m",
          pca_radius_m, "(0, 10] m");
  require(max_candidates >= 1 && max_candidates <= 1000000, "max_candidates", max_candidates,
          "1..1000000");
  require(max_planes >= 1 && max_planes <= 100000, "max_planes", max_planes, "1..100000");
  require(std::isfinite(edge_clearance_m) && edge_clearance_m >= 0.0 && edge_clearance_m <= 10.0,
          "edge_clearance_m", edge_clearance_m, "0..10 m");
}

bool ReferencePlane::edge_usable(const BoundaryEdge& edge, const Eigen::Vector2d& viewer) const {
  const double side = normal.dot(viewer - m1.position);
  if (side == 0.0) return false;
  return side > 0.0 ? !edge.blocked_positive : !edge.blocked_negative;
}

std::vector<ReferencePlane> fit_reference_planes(std::span<const MapPoint> points,
                                                 const ReferencePlaneParams& params) {
  params.validate();
  std::vector<MapPoint> usable;
  usable.reserve(points.size());
  for (const MapPoint& p : points) {
    if (usable_point(p)) usable.push_back(p);
  }
  return Extractor(usable, params).run();
}

std::vector<ReferencePlane> fit_reference_planes(const ObjectMap& map,
                                                 const ReferencePlaneParams& params) {
  std::vector<MapPoint> points;
  points.reserve(map.size());
  map.for_each([&](PointId, const MapPoint& p) {
    if (!p.tentative) points.push_back(p);
  });
  return fit_reference_planes(points, params);
}

}  // namespace scooter::estimation
