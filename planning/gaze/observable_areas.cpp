// Building the observable areas (Kidono, Miura, Shirai 2002, sec. 3.2.1): the teach
// sightings of each point become angular sectors around the point, merged and packed.
#include "planning/gaze/observable_areas.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "estimation/pose.hpp"

namespace scooter::planning {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

double normalized(double angle_rad) {
  double a = std::fmod(angle_rad, kTwoPi);
  if (a < 0.0) a += kTwoPi;
  return a >= kTwoPi ? 0.0 : a;
}

struct Interval {
  double start = 0.0;  // [0, 2 pi)
  double width = 0.0;
  double end() const { return start + width; }
};

// Union of intervals on the circle, in place; the result is sorted by start.
void merge_on_circle(std::vector<Interval>& in) {
  for (const Interval& i : in) {
    if (i.width >= kTwoPi) {
      in.assign(1, Interval{0.0, kTwoPi});
      return;
    }
  }
  std::sort(in.begin(), in.end(),
            [](const Interval& a, const Interval& b) { return a.start < b.start; });
  std::size_t out = 0;
  for (std::size_t i = 1; i < in.size(); ++i) {
    Interval& cur = in[out];
    if (in[i].start <= cur.end()) {
      cur.width = std::max(cur.end(), in[i].end()) - cur.start;
    } else {
      in[++out] = in[i];
    }
  }
  in.resize(in.empty() ? 0 : out + 1);
  // The last interval may run past 2 pi into the first ones.
  while (in.size() > 1 && in.back().end() >= in.front().start + kTwoPi) {
    Interval& last = in.back();
    last.width = std::max(last.end(), in.front().end() + kTwoPi) - last.start;
    in.erase(in.begin());
  }
  if (!in.empty() && in.back().width >= kTwoPi) in.assign(1, Interval{0.0, kTwoPi});
}

}  // namespace

ObservableAreas::ObservableAreas(const estimation::ObjectMap& map,
                                 const estimation::ViewpointHistory& history, const ViewModel& view,
                                 const ObservableAreaParams& params)
    : params_(params) {
  if (!std::isfinite(params_.tolerance_rad) || params_.tolerance_rad < 0.0 ||
      params_.tolerance_rad > std::numbers::pi) {
    std::ostringstream m;
    m << "observable area parameter tolerance_rad = " << params_.tolerance_rad
      << ": expected 0..pi rad";
    throw std::invalid_argument(m.str());
  }
  if (params_.bridge_viewpoints < 0) {
    throw std::invalid_argument("observable area parameter bridge_viewpoints = " +
                                std::to_string(params_.bridge_viewpoints) + ": expected >= 0");
  }
  if (!std::isfinite(params_.cell_size_m) || params_.cell_size_m <= 0.0) {
    std::ostringstream m;
    m << "observable area parameter cell_size_m = " << params_.cell_size_m
      << ": expected a finite size > 0 m";
    throw std::invalid_argument(m.str());
  }
  const std::size_t slots = map.capacity();
  rows_.assign(slots, Row{});

  // Sightings per slot, as lists of viewpoint indices in time order (compressed rows).
  std::vector<uint32_t> count(slots, 0), last(slots, UINT32_MAX);
  for (std::size_t v = 0; v < history.size(); ++v) {
    for (const estimation::PointId id : history.seen(v)) {
      if (map.find(id) == nullptr || last[id.slot] == v) continue;
      last[id.slot] = static_cast<uint32_t>(v);
      ++count[id.slot];
    }
  }
  std::vector<uint32_t> offset(slots + 1, 0);
  for (std::size_t s = 0; s < slots; ++s) offset[s + 1] = offset[s] + count[s];
  std::vector<uint32_t> seen_by(offset[slots]);
  std::vector<uint32_t> fill(offset.begin(), offset.end() - 1);
  std::fill(last.begin(), last.end(), UINT32_MAX);
  for (std::size_t v = 0; v < history.size(); ++v) {
    for (const estimation::PointId id : history.seen(v)) {
      if (map.find(id) == nullptr || last[id.slot] == v) continue;
      last[id.slot] = static_cast<uint32_t>(v);
      seen_by[fill[id.slot]++] = static_cast<uint32_t>(v);
    }
  }

  std::vector<Eigen::Vector2d> cameras(history.size());
  for (std::size_t v = 0; v < history.size(); ++v) {
    cameras[v] = view.camera_position(history[v].pose.mean);
  }

  const double tol = params_.tolerance_rad;
  std::vector<Interval> intervals;
  std::vector<AreaPoint> unsorted;
  map.for_each([&](estimation::PointId id, const estimation::MapPoint& point) {
    const uint32_t first = offset[id.slot], n = count[id.slot];
    if (n == 0) return;
    intervals.clear();
    const Eigen::Vector2d& m = point.position;
    auto bearing = [&](uint32_t v) {
      const Eigen::Vector2d d = cameras[v] - m;
      return std::atan2(d.y(), d.x());
    };
    for (uint32_t k = 0; k < n; ++k) {
      const uint32_t v = seen_by[first + k];
      const double b = bearing(v);
      // Assumption (a): on the line to the viewpoint that saw it.
      intervals.push_back({normalized(b - tol), 2.0 * tol});
      if (k + 1 == n) continue;
      const uint32_t w = seen_by[first + k + 1];
      const uint32_t between = w - v - 1;
      bool span = between == 0;
      if (!span && between <= static_cast<uint32_t>(params_.bridge_viewpoints)) {
        span = true;  // unless a viewpoint in between had it in view and missed it
        for (uint32_t j = v + 1; j < w && span; ++j) {
          const auto& vp = history[j];
          if (view.predict(m, cameras[j], vp.pose.mean.z() + vp.pan_rad, 0.0, nullptr))
            span = false;
        }
      }
      if (!span) continue;
      // Assumption (b): anywhere between two consecutive viewpoints, the shorter arc.
      const double bw = bearing(w);
      const double delta = estimation::wrap_angle(bw - b);
      const double lo = delta >= 0.0 ? b : bw;
      intervals.push_back({normalized(lo - tol), std::abs(delta) + 2.0 * tol});
    }
    merge_on_circle(intervals);
    AreaPoint a;
    a.x = m.x();
    a.y = m.y();
    a.cxx = point.covariance(0, 0);
    a.cxy = point.covariance(0, 1);
    a.cyy = point.covariance(1, 1);
    a.first_sector = static_cast<uint32_t>(sectors_.size());
    a.sector_count = static_cast<uint32_t>(intervals.size());
    a.id = id;
    for (const Interval& i : intervals) {
      sectors_.push_back({static_cast<float>(i.start), static_cast<float>(i.width)});
    }
    unsorted.push_back(a);
    rows_[id.slot].sightings = n;
  });
  sectors_.shrink_to_fit();

  // The point store, sorted by grid cell (counting sort). A sparse, wide map gets coarser
  // cells so that the grid stays within a few cells per point.
  if (unsorted.empty()) return;
  double x0 = unsorted[0].x, x1 = x0, y0 = unsorted[0].y, y1 = y0;
  for (const AreaPoint& a : unsorted) {
    x0 = std::min(x0, a.x);
    x1 = std::max(x1, a.x);
    y0 = std::min(y0, a.y);
    y1 = std::max(y1, a.y);
  }
  double cell = params_.cell_size_m;
  const double max_cells = 4.0 * static_cast<double>(unsorted.size()) + 4096.0;
  const double area = (x1 - x0 + cell) * (y1 - y0 + cell);
  if (area / (cell * cell) > max_cells) cell = std::sqrt(area / max_cells);
  origin_x_ = x0;
  origin_y_ = y0;
  inv_cell_ = 1.0 / cell;
  nx_ = static_cast<int>(std::floor((x1 - x0) * inv_cell_)) + 1;
  ny_ = static_cast<int>(std::floor((y1 - y0) * inv_cell_)) + 1;
  const std::size_t cells = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  cell_start_.assign(cells + 1, 0);
  auto cell_of = [&](const AreaPoint& a) {
    return static_cast<std::size_t>(cell_y(a.y)) * static_cast<std::size_t>(nx_) +
           static_cast<std::size_t>(cell_x(a.x));
  };
  for (const AreaPoint& a : unsorted) ++cell_start_[cell_of(a) + 1];
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  store_.resize(unsorted.size());
  std::vector<uint32_t> cursor(cell_start_.begin(), cell_start_.end() - 1);
  for (const AreaPoint& a : unsorted) {
    const uint32_t at = cursor[cell_of(a)]++;
    store_[at] = a;
    rows_[a.id.slot].generation = a.id.generation;
    rows_[a.id.slot].index = at;
  }
}

const AreaPoint* ObservableAreas::find(estimation::PointId id) const {
  if (id.generation == 0 || id.slot >= rows_.size()) return nullptr;
  const Row& r = rows_[id.slot];
  return r.generation == id.generation ? &store_[r.index] : nullptr;
}

bool ObservableAreas::observable(estimation::PointId id, const Eigen::Vector2d& from) const {
  const AreaPoint* p = find(id);
  return p != nullptr &&
         in_sectors(p->first_sector, p->sector_count, std::atan2(from.y() - p->y, from.x() - p->x));
}

bool ObservableAreas::observable_at_bearing(estimation::PointId id, double bearing_rad) const {
  const AreaPoint* p = find(id);
  return p != nullptr && in_sectors(p->first_sector, p->sector_count, bearing_rad);
}

bool ObservableAreas::observable_at_bearing(const AreaPoint& point, double bearing_rad) const {
  return in_sectors(point.first_sector, point.sector_count, bearing_rad);
}

bool ObservableAreas::in_sectors(uint32_t first, uint32_t count, double bearing_rad) const {
  const double b = normalized(bearing_rad);
  for (uint32_t i = first; i < first + count; ++i) {
    double d = b - static_cast<double>(sectors_[i].start_rad);
    if (d < 0.0) d += kTwoPi;
    if (d <= static_cast<double>(sectors_[i].width_rad)) return true;
  }
  return false;
}

std::span<const ObservableSector> ObservableAreas::sectors(estimation::PointId id) const {
  const AreaPoint* p = find(id);
  if (p == nullptr) return {};
  return {sectors_.data() + p->first_sector, p->sector_count};
}

uint32_t ObservableAreas::sightings(estimation::PointId id) const {
  return find(id) == nullptr ? 0 : rows_[id.slot].sightings;
}

std::size_t ObservableAreas::memory_bytes() const {
  return rows_.capacity() * sizeof(Row) + sectors_.capacity() * sizeof(ObservableSector) +
         store_.capacity() * sizeof(AreaPoint) + cell_start_.capacity() * sizeof(uint32_t);
}

}  // namespace scooter::planning
