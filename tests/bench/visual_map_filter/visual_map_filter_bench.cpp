// Benchmark of the visual-map EKF (issue 10 item 5): one update (candidates, appearance
// matching to the landmarks predicted from the pose, gating, fusion) against the interpolated
// map trained on lab's 2 m x 2 m relocalize grid, beside one localization without a prior by
// the 001 method (VisualMap::localize) of the same images, against the localize budget (5 ms).
// With --seeds A-B it first runs the lawn-mower path of visual_map_filter_run.hpp for each seed
// and prints the filter-vs-odometry table of docs/results.md (--noise-scale=K multiplies the
// paper's odometry noise, --set=KEY=VALUE overrides a config key, --spacing=M sets the training
// grid's spacing: at 0.4 m the map update adds the path's images where no grid image is near). One
// thread; the timing summary is thread CPU time, median of runs.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "app/daemon_options.hpp"
#include "config/loader.hpp"
#include "estimation/attention.hpp"
#include "estimation/visual_map.hpp"
#include "estimation/visual_map_filter.hpp"
#include "rt/clock.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/relocalize.hpp"
#include "sim/scooter_sim/visual_map_filter_run.hpp"
#include "sim/world.hpp"
#include "tests/bench/bench_timing.hpp"

namespace {

namespace est = scooter::estimation;
namespace sim = scooter::sim;

void accuracy_table(const sim::World& world, const scooter::config::Config& config, int first,
                    int last, double noise_scale, double spacing_m) {
  std::printf(
      "| seed | steps | path m | usable landmarks | filter mean | max | final | odometry mean | "
      "max | final | heading filter / odometry | fused per update | within 3 sigma | images "
      "added |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  double f = 0.0, o = 0.0;
  for (int seed = first; seed <= last; ++seed) {
    sim::FilterPathOptions opt;
    opt.seed = static_cast<uint64_t>(seed);
    opt.translation_noise *= noise_scale;
    opt.rotation_noise *= noise_scale;
    opt.spacing_m = spacing_m;
    const sim::FilterPathResult r = sim::run_filter_path(world, config, opt);
    std::printf(
        "| %d | %zu | %.1f | %d | %.3f m | %.3f m | %.3f m | %.3f m | %.3f m | %.3f m | %.2f / "
        "%.2f deg | %.1f | %.0f %% | %d |\n",
        seed, r.steps.size(), r.path_length_m, r.usable_landmarks, r.filter_error_mean_m,
        r.filter_error_max_m, r.filter_error_final_m, r.odom_error_mean_m, r.odom_error_max_m,
        r.odom_error_final_m, r.filter_heading_error_mean_deg, r.odom_heading_error_mean_deg,
        r.accepted_mean, 100.0 * r.within_3_sigma, r.images_added);
    std::fflush(stdout);
    f += r.filter_error_mean_m;
    o += r.odom_error_mean_m;
  }
  const int n = last - first + 1;
  std::printf("\nmean over seeds %d-%d: filter %.3f m, odometry %.3f m\n\n", first, last, f / n,
              o / n);
}

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  int first = 0, last = -1;
  double noise_scale = 1.0;
  double spacing_m = 0.2;
  std::vector<char*> rest;
  std::vector<std::string> overrides;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--seeds=", 8) == 0) {
      if (std::sscanf(argv[i] + 8, "%d-%d", &first, &last) != 2 || first < 1 || last < first) {
        std::fprintf(stderr, "visual_map_filter_bench: --seeds=%s, expected A-B (1 <= A <= B)\n",
                     argv[i] + 8);
        return 2;
      }
    } else if (std::strncmp(argv[i], "--set=", 6) == 0) {
      overrides.emplace_back(argv[i] + 6);
    } else if (std::strncmp(argv[i], "--spacing=", 10) == 0) {
      spacing_m = std::atof(argv[i] + 10);
      if (!(spacing_m >= 0.05 && spacing_m <= 2.0)) {
        std::fprintf(stderr, "visual_map_filter_bench: --spacing=%s, expected 0.05..2 m\n",
                     argv[i] + 10);
        return 2;
      }
    } else if (std::strncmp(argv[i], "--noise-scale=", 14) == 0) {
      noise_scale = std::atof(argv[i] + 14);
      if (!(noise_scale > 0.0)) {
        std::fprintf(stderr,
                     "visual_map_filter_bench: --noise-scale=%s, expected a positive factor\n",
                     argv[i] + 14);
        return 2;
      }
    } else {
      rest.push_back(argv[i]);
    }
  }
  int rest_argc = static_cast<int>(rest.size());
  const scooter::config::Config config =
      scooter::config::load_config(SCOOTER_SOURCE_DIR "/config/sim.toml", overrides);
  const sim::World world = sim::load_world(SCOOTER_SOURCE_DIR "/sim/worlds/lab.toml");
  if (last >= first) accuracy_table(world, config, first, last, noise_scale, spacing_m);

  // The relocalize grid of lab (centre (1.8, 2.4), heading 0), both maps trained on it.
  const est::StereoParams stereo = scooter::app::daemon_options(config).stereo;
  const sim::CameraModel camera = sim::camera_model(stereo);
  sim::RenderOptions ro;
  ro.noise_sigma = 2.0;
  sim::StereoRenderer renderer(world, sim::Phase::kTeach, camera, ro);
  est::PoseEstimate start;
  start.mean = Eigen::Vector3d(1.8, 2.4, 0.0);
  start.covariance = Eigen::Vector3d(0.01, 0.01, 0.001).asDiagonal();
  est::VisualMapFilter filter(scooter::app::visual_map_filter_params(config, stereo),
                              est::MotionParams{}, camera.width, camera.height, start);
  std::vector<est::TrainingImage> training;
  std::vector<Eigen::Vector2d> grid;
  for (int iy = 0; iy <= 10; ++iy)
    for (int ix = 0; ix <= 10; ++ix) grid.emplace_back(0.8 + 0.2 * ix, 1.4 + 0.2 * iy);
  std::stable_sort(grid.begin(), grid.end(), [](const auto& a, const auto& b) {
    return (a - Eigen::Vector2d(1.8, 2.4)).norm() < (b - Eigen::Vector2d(1.8, 2.4)).norm();
  });
  cv::Mat left, right;
  for (const Eigen::Vector2d& g : grid) {
    renderer.render({g.x(), g.y(), 0.0}, 0.0, left, right);
    filter.insert(left, Eigen::Vector3d(g.x(), g.y(), 0.0), 0.0);
    training.push_back({left.clone(), g});
  }
  est::VisualMap map(training, sim::visual_map_params(config));
  struct View {
    cv::Mat image;
    Eigen::Vector3d pose;
  };
  std::vector<View> views;
  for (int i = 0; i < 16; ++i) {
    const Eigen::Vector3d pose(0.9 + 0.11 * i, 1.5 + 0.12 * i, 0.0);
    renderer.render({pose.x(), pose.y(), pose.z()}, 0.0, left, right);
    views.push_back({left.clone(), pose});
  }
  scooter::rt::VirtualClock clock;
  const scooter::rt::Deadline never(clock, INT64_MAX);
  // Each update from a prior 3 cm off the truth, as along a path.
  const auto one_update = [&](size_t i) {
    est::PoseEstimate prior = start;
    prior.mean = views[i].pose + Eigen::Vector3d(0.03, -0.02, 0.005);
    filter.set_pose(prior);
    return filter.update(views[i].image, 0.0, never);
  };
  benchmark::RegisterBenchmark("visual_map_filter/update", [&](benchmark::State& st) {
    size_t i = 0;
    est::FilterUpdateStats s;
    for (auto _ : st) {
      s = one_update(i++ % views.size());
      benchmark::DoNotOptimize(s.correction);
    }
    st.counters["matched"] = s.matched;
    st.counters["accepted"] = s.accepted;
  })->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("visual_map/localize_001", [&](benchmark::State& st) {
    size_t i = 0;
    for (auto _ : st) {
      const est::Localization loc = map.localize(views[i++ % views.size()].image);
      benchmark::DoNotOptimize(loc.estimate);
    }
  })->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();

  double matched = 0.0, predicted = 0.0;
  const double upd = scooter::bench::median_cpu_ms(64, [&](int i) {
    const est::FilterUpdateStats s = one_update(static_cast<size_t>(i) % views.size());
    matched += s.matched;
    predicted += s.predicted;
  });
  est::AttentionOperator attention(filter.params().attention, camera.width, camera.height);
  const double att = scooter::bench::median_cpu_ms(
      64, [&](int i) { attention.detect(views[static_cast<size_t>(i) % views.size()].image); });
  const double loc = scooter::bench::median_cpu_ms(
      16, [&](int i) { map.localize(views[static_cast<size_t>(i) % views.size()].image); });
  std::printf(
      "\nthread CPU time, median: visual-map EKF update %.2f ms (localize budget 5 ms) with %.1f "
      "landmarks matched of %.0f usable on average; 001 localization without a prior %.2f ms; "
      "ratio update / localization %.2f\n",
      upd, matched / 64.0, predicted / 64.0, loc, upd / std::max(1e-9, loc));
  std::printf(
      "of the update, the attention operator alone %.2f ms, the rest (encoding, prediction, "
      "matching, gating, fusion) %.2f ms\n",
      att, upd - att);
  std::printf("interpolated map: %d landmarks, %d usable, %d images\n",
              static_cast<int>(filter.landmarks().size()), filter.usable_landmarks(),
              filter.images());
  return 0;
}
