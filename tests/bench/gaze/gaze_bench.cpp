// Benchmark: gaze selection (planning/gaze/gaze_selector.hpp) per viewpoint with 1k, 10k
// and 100k map points in range and observable, all in one run. Prints p50/p99 of the
// coarse-to-fine search (thread CPU time), its ratio to the gaze stage budget (3 ms,
// DESIGN.md section 3), the ratio against an exhaustive search over a 1-degree grid of psi
// measured in the same process, how much log|U| the coarse-to-fine search gives away, and
// what a real 3 ms deadline does to it. The selector runs as configured by default
// (gaze.max_points = 20000), the exhaustive peer on every point.
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "planning/gaze/gaze_selector.hpp"
#include "tests/bench/bench_timing.hpp"

namespace est = scooter::estimation;
namespace pl = scooter::planning;

namespace {

constexpr double kDeg = pl::GazeParams::kDeg;
constexpr double kBudgetMs = 3.0;

int64_t monotonic_ns(const void*) {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

est::StereoParams stereo() {
  est::StereoParams p;
  p.camera.focal_px = 400.0;
  p.camera.cx_px = 320.0;
  p.camera.cy_px = 240.0;
  p.camera.width = 640;
  p.camera.height = 480;
  p.camera.baseline_m = 0.12;
  p.head_offset_m = Eigen::Vector2d(-0.2, 0.0);
  p.max_range_m = 6.0;
  return p;
}

struct Row {
  std::size_t points = 0;
  double considered = 0, in_view = 0, candidates = 0, decimation = 0;
  double p50 = 0, p99 = 0, exhaustive_p50 = 0, exhaustive_p99 = 0;
  double loss_mean = 0, loss_max = 0;     // log|U| planned - exhaustive, >= 0
  double cut_fraction = 0, cut_loss = 0;  // with a real 3 ms deadline (wall clock)
  double no_answer_fraction = 0;          // ... cut before one pan was evaluated
  double gather_p50 = 0;                  // gathering the candidates + one pan
};

// `tiles` copies of a room of `per_tile` points: wall segments at random about the tile's
// centre, all within 5 m of it; tiles 12 m apart, so from tile 0 only its own points are in
// range. One tile of N points is the stress case (every point in range); N / 1000 tiles of
// 1000 points is a large map at constant density (the cost must stay local).
Row run(std::size_t tiles, std::size_t per_tile, int viewpoints) {
  const std::size_t target = tiles * per_tile;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  est::MapParams mp;
  mp.capacity = 250'000;  // the same configured capacity for every size
  est::ObjectMap map(mp);
  est::ViewpointParams vparams;
  vparams.capacity = 36 * tiles + 16;
  vparams.id_capacity = 40 * target + 16;
  est::ViewpointHistory history(vparams);
  std::vector<est::PointId> tile_ids;
  for (std::size_t t = 0; t < tiles; ++t) {
    const Eigen::Vector2d origin(12.0 * static_cast<double>(t % 10),
                                 12.0 * static_cast<double>(t / 10));
    tile_ids.clear();
    while (tile_ids.size() < per_tile) {
      const double a = 2.0 * std::numbers::pi * uni(rng);
      const double r = 1.5 + 3.0 * uni(rng);
      const Eigen::Vector2d centre = origin + Eigen::Vector2d(r * std::cos(a), r * std::sin(a));
      const double dir = std::numbers::pi * uni(rng);
      const Eigen::Vector2d along(std::cos(dir), std::sin(dir));
      const std::size_t n = std::min<std::size_t>(per_tile - tile_ids.size(), 200);
      for (std::size_t i = 0; i < n; ++i) {
        est::MapPoint p;
        p.position = centre + (static_cast<double>(i) / 200.0 - 0.5) * 1.0 * along;
        const double s = 0.01 + 0.04 * uni(rng);
        p.covariance = Eigen::Matrix2d::Identity() * s * s;
        if (const auto id = map.insert(p)) tile_ids.push_back(*id);
      }
    }
    // Teach: a ring of viewpoints about the tile's centre that saw all its points.
    for (int k = 0; k < 36; ++k) {
      const double a = k * 10.0 * kDeg;
      est::PoseEstimate pose;
      pose.mean =
          Eigen::Vector3d(origin.x() + 0.3 * std::cos(a), origin.y() + 0.3 * std::sin(a), a);
      history.add(0, pose, 0.0, tile_ids);
    }
  }
  const pl::ViewModel view(stereo());
  const pl::ObservableAreas areas(map, history, view, {});

  // The deployed configuration (the defaults, max_points = 20000: a denser view is
  // decimated) against an exhaustive search over every point and every degree.
  const pl::GazeParams planned;
  pl::GazeParams exhaustive = planned;
  exhaustive.max_points = 250'000;
  exhaustive.coarse_step_rad = 1.0 * kDeg;  // every degree of the range, no refinement
  exhaustive.fine_step_rad = 1.0 * kDeg;
  exhaustive.max_candidates = 1000;
  pl::GazeSelector fast(map, areas, stereo(), planned);
  pl::GazeSelector slow(map, areas, stereo(), exhaustive);

  Row row;
  row.points = map.size();
  std::vector<double> t_fast, t_slow, t_gather, loss, cut_loss;
  int cut = 0, none = 0;
  for (int i = 0; i < viewpoints; ++i) {
    pl::GazeRequest request;
    request.viewpoint.mean = Eigen::Vector3d(0.2 * (uni(rng) - 0.5), 0.2 * (uni(rng) - 0.5),
                                             2.0 * std::numbers::pi * uni(rng));
    request.viewpoint.covariance.diagonal() << 0.0025, 0.0025, 1e-4;
    request.time_to_viewpoint_s = 2.0;  // the whole range is reachable
    double t0 = scooter::bench::thread_cpu_ms();
    const pl::GazeChoice a = fast.select(request);
    double t1 = scooter::bench::thread_cpu_ms();
    const pl::GazeChoice b = slow.select(request);
    double t2 = scooter::bench::thread_cpu_ms();
    (void)fast.evaluate(request.viewpoint, 0.0);  // gathering + one pan
    const double t3 = scooter::bench::thread_cpu_ms();
    t_gather.push_back(t3 - t2);
    t_fast.push_back(t1 - t0);
    t_slow.push_back(t2 - t1);
    // Quality: the exact |U| (every point) at the chosen pan against the exhaustive best.
    loss.push_back(slow.evaluate(request.viewpoint, a.pan_rad).log_det_u - b.log_det_u);
    row.considered += a.points_considered;
    row.in_view += a.points_in_view;
    row.candidates += a.candidates_evaluated;
    row.decimation = std::max<double>(row.decimation, a.decimation);
    // The stage as the loop runs it: a real 3 ms deadline on the monotonic clock.
    const est::SearchDeadline deadline{
        monotonic_ns(nullptr) + static_cast<int64_t>(kBudgetMs * 1e6), &monotonic_ns, nullptr};
    const pl::GazeChoice c = fast.select(request, deadline);
    if (c.cut_by_deadline) ++cut;
    if (c.candidates_evaluated == 0) ++none;
    if (c.candidates_evaluated > 0) {
      cut_loss.push_back(slow.evaluate(request.viewpoint, c.pan_rad).log_det_u - b.log_det_u);
    }
  }
  const double n = viewpoints;
  row.considered /= n;
  row.in_view /= n;
  row.candidates /= n;
  row.p50 = scooter::bench::percentile(t_fast, 0.5);
  row.p99 = scooter::bench::percentile(t_fast, 0.99);
  row.exhaustive_p50 = scooter::bench::percentile(t_slow, 0.5);
  row.exhaustive_p99 = scooter::bench::percentile(t_slow, 0.99);
  for (double l : loss) row.loss_mean += l / n;
  row.loss_max = *std::max_element(loss.begin(), loss.end());
  row.cut_fraction = cut / n;
  for (double l : cut_loss) row.cut_loss += l / static_cast<double>(cut_loss.size());
  row.no_answer_fraction = none / n;
  row.gather_p50 = scooter::bench::percentile(t_gather, 0.5);
  return row;
}

void print_header() {
  std::printf("%8s %9s %8s %6s %4s %9s %9s %8s %10s %11s %11s %8s %9s %9s %7s %7s %9s\n", "points",
              "in_range", "in_view", "cands", "dec", "p50_ms", "p99_ms", "p99/bud", "gather_ms",
              "exh_p50_ms", "exh_p99_ms", "p50/exh", "dlogU_avg", "dlogU_max", "cut3ms", "none",
              "cut_dlogU");
}

void print(const Row& r) {
  std::printf(
      "%8zu %9.0f %8.0f %6.1f %4.0f %9.3f %9.3f %8.2f %10.3f %11.3f %11.3f %8.3f %9.4f %9.4f "
      "%6.0f%% "
      "%6.0f%% %9.4f\n",
      r.points, r.considered, r.in_view, r.candidates, r.decimation, r.p50, r.p99,
      r.p99 / kBudgetMs, r.gather_p50, r.exhaustive_p50, r.exhaustive_p99, r.p50 / r.exhaustive_p50,
      r.loss_mean, r.loss_max, 100.0 * r.cut_fraction, 100.0 * r.no_answer_fraction, r.cut_loss);
}

}  // namespace

int main(int argc, char** argv) {
  const int viewpoints = argc > 1 ? std::atoi(argv[1]) : 100;
  std::printf("gaze selection per viewpoint, %d viewpoints, thread CPU time, budget %.1f ms\n",
              viewpoints, kBudgetMs);
  std::printf("\nall map points in range of the viewpoint (stress):\n");
  print_header();
  for (const std::size_t n : {1'000u, 10'000u, 100'000u}) print(run(1, n, viewpoints));
  std::printf("\nmap at constant density (rooms of 1000 points 12 m apart):\n");
  print_header();
  for (const std::size_t n : {1'000u, 10'000u, 100'000u}) print(run(n / 1000, 1000, viewpoints));
  return 0;
}
