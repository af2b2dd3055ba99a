// Benchmark: plan time of the Hybrid-A* planner (planning/planner.hpp) on grids built from
// the shipped worlds (sim/worlds/*.toml): walls and box faces sampled into an ObjectMap with
// small covariances, start = the world's robot start, goal = its repeat goal. The peer, in
// the same run on the same grid, is a plain 8-connected grid A* of the front-wheel point over
// the enlarged regions (no heading, no curvature bound: a lower bound on the work). Nav2's
// Smac Hybrid-A* reports 2-20 ms on a 147k-cell map.
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <queue>
#include <string>
#include <vector>

#include "planning/planner.hpp"
#include "sim/world.hpp"
#include "tests/bench/bench_timing.hpp"

namespace pl = scooter::planning;
namespace est = scooter::estimation;

namespace {

// 8-connected A* over cells that are not blocked (the front wheel as a point), octile
// heuristic; arrays allocated once.
class GridAStar {
 public:
  explicit GridAStar(const pl::GridMap& grid)
      : grid_(grid), g_(grid.cells()), closed_(grid.cells()) {}

  double plan(const Eigen::Vector2d& start, const Eigen::Vector2d& goal) {
    std::fill(g_.begin(), g_.end(), std::numeric_limits<float>::infinity());
    std::fill(closed_.begin(), closed_.end(), 0);
    const int nx = grid_.nx(), ny = grid_.ny();
    const int sx = grid_.cell_x(start.x()), sy = grid_.cell_y(start.y());
    const int gx = grid_.cell_x(goal.x()), gy = grid_.cell_y(goal.y());
    auto h = [&](int x, int y) {
      const double dx = std::abs(x - gx), dy = std::abs(y - gy);
      return (std::max(dx, dy) + (std::sqrt(2.0) - 1.0) * std::min(dx, dy)) * grid_.resolution();
    };
    using Item = std::pair<double, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
    g_[sy * nx + sx] = 0.0f;
    open.push({h(sx, sy), sy * nx + sx});
    static constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
    static constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
    while (!open.empty()) {
      const int idx = open.top().second;
      open.pop();
      if (closed_[idx]) continue;
      closed_[idx] = 1;
      const int x = idx % nx, y = idx / nx;
      if (x == gx && y == gy) return static_cast<double>(g_[idx]);
      for (int k = 0; k < 8; ++k) {
        const int ax = x + kDx[k], ay = y + kDy[k];
        if (ax < 0 || ay < 0 || ax >= nx || ay >= ny || grid_.blocked(ax, ay)) continue;
        const float ng =
            g_[idx] + static_cast<float>((k < 4 ? 1.0 : std::sqrt(2.0)) * grid_.resolution());
        const int a = ay * nx + ax;
        if (ng < g_[a]) {
          g_[a] = ng;
          open.push({static_cast<double>(ng) + h(ax, ay), a});
        }
      }
    }
    return -1.0;
  }

 private:
  const pl::GridMap& grid_;
  std::vector<float> g_;
  std::vector<uint8_t> closed_;
};

struct Case {
  std::string name;
  std::unique_ptr<est::ObjectMap> map;
  std::unique_ptr<pl::GridMap> grid;
  std::unique_ptr<pl::Planner> planner;
  std::unique_ptr<GridAStar> peer;
  pl::Pose2 start;
  pl::Goal goal;
  double build_ms = 0.0;
};

pl::PlannerParams planner_params() {
  pl::PlannerParams p;  // the config defaults (planning.*, robot.*)
  p.turning_radius_m = 1.1 * pl::min_turning_radius(1.0, 40.0 * M_PI / 180.0);
  return p;
}

std::vector<Case> load_cases() {
  std::vector<Case> cases;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(SCOOTER_SOURCE_DIR "/sim/worlds")) {
    if (e.path().extension() == ".toml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    const scooter::sim::World world = scooter::sim::load_world(f);
    Case c;
    c.name = world.name;
    est::MapParams mp;
    mp.capacity = 200'000;
    c.map = std::make_unique<est::ObjectMap>(mp);
    for (const auto& s : world.surfaces(scooter::sim::Phase::kTeach)) {
      const double len = (s.b - s.a).norm();
      const int n = std::max(1, static_cast<int>(std::ceil(len / 0.05)));
      for (int i = 0; i <= n; ++i) {
        est::MapPoint p;
        p.position = s.a + (s.b - s.a) * (static_cast<double>(i) / n);
        p.covariance = Eigen::Matrix2d::Identity() * 0.02 * 0.02;
        c.map->insert(p);
      }
    }
    const double t0 = scooter::bench::thread_cpu_ms();
    pl::GridMap::Build b = pl::GridMap::from_map(*c.map, pl::GridParams{});
    c.build_ms = scooter::bench::thread_cpu_ms() - t0;
    if (!b.grid) {
      std::fprintf(stderr, "%s: %s\n", c.name.c_str(), b.message.c_str());
      continue;
    }
    c.grid = std::make_unique<pl::GridMap>(std::move(*b.grid));
    c.planner = std::make_unique<pl::Planner>(*c.grid, planner_params());
    c.peer = std::make_unique<GridAStar>(*c.grid);
    c.start = {world.start.x, world.start.y, world.start.theta};
    c.goal = {world.goal.x(), world.goal.y(), std::nullopt};
    cases.push_back(std::move(c));
  }
  return cases;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<Case> cases = load_cases();
  for (Case& c : cases) {
    benchmark::RegisterBenchmark(("hybrid_astar/" + c.name).c_str(), [&c](benchmark::State& st) {
      pl::PlanResult r;
      for (auto _ : st) {
        r = c.planner->plan(c.start, c.goal);
        benchmark::DoNotOptimize(r.status);
      }
      st.counters["cells"] = static_cast<double>(c.grid->cells());
      st.counters["path_m"] = r.path.length();
      st.counters["expansions"] = static_cast<double>(r.stats.expansions);
    })->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("grid_astar/" + c.name).c_str(), [&c](benchmark::State& st) {
      double len = 0.0;
      for (auto _ : st) {
        len = c.peer->plan(c.start.position(), {c.goal.x, c.goal.y});
        benchmark::DoNotOptimize(len);
      }
      st.counters["cells"] = static_cast<double>(c.grid->cells());
      st.counters["path_m"] = len;
    })->Unit(benchmark::kMillisecond);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();

  // The summary: thread CPU time per plan (median of runs), the ratio to the peer.
  // nav2: the ratio to Nav2 Smac Hybrid-A*'s upper figure, 20 ms (<= 1: at least as fast).
  constexpr double kNav2Ms = 20.0;
  std::printf("\n%-18s %8s %9s %10s %8s %8s %10s %9s %8s %10s %9s %8s %8s\n", "world", "cells",
              "grid_ms", "status", "path_m", "peer_m", "hybrid_ms", "search_ms", "peer_ms", "ratio",
              "expansions", "analytic", "nav2");
  for (Case& c : cases) {
    std::vector<double> hy, pe;
    pl::PlanResult r;
    double peer_len = 0.0;
    for (int i = 0; i < 15; ++i) {
      double t0 = scooter::bench::thread_cpu_ms();
      r = c.planner->plan(c.start, c.goal);
      hy.push_back(scooter::bench::thread_cpu_ms() - t0);
      t0 = scooter::bench::thread_cpu_ms();
      peer_len = c.peer->plan(c.start.position(), {c.goal.x, c.goal.y});
      pe.push_back(scooter::bench::thread_cpu_ms() - t0);
    }
    std::sort(hy.begin(), hy.end());
    std::sort(pe.begin(), pe.end());
    const double h50 = hy[hy.size() / 2], p50 = pe[pe.size() / 2];
    std::printf("%-18s %8zu %9.1f %10s %8.2f %8.2f %10.2f %9.2f %8.2f %10.2f %9zu %8zu %8.2f\n",
                c.name.c_str(), c.grid->cells(), c.build_ms, pl::plan_status_name(r.status),
                r.path.length(), peer_len, h50, r.stats.search_ms, p50, h50 / std::max(1e-9, p50),
                r.stats.expansions, r.stats.analytic_attempts, h50 / kNav2Ms);
  }
  std::printf(
      "(peer_m: the 8-connected grid A* length of the front-wheel point, -1 when its start or goal "
      "cell lies in an enlarged region; Nav2 Smac Hybrid-A*: "
      "2-20 ms on a 147k-cell map)\n");
  return 0;
}
