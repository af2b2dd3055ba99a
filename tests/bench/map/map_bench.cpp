// Benchmark: map integration + range-profile localization per observation at 1k, 10k and
// 100k map points, all in one run, printing p50/p99 and the ratio 100k / 1k (issue 6 goal:
// <= 1.5, i.e. the grid index makes the cost depend on the points near the robot only).
// The map grows by tiling L-shaped rooms at constant density; the robot drives in room 0.
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "tests/bench/bench_timing.hpp"
#include "tests/unit/estimation/synthetic_scene.hpp"

namespace est = scooter::estimation;

namespace {

struct Figures {
  std::size_t points = 0;
  double integrate_p50_us = 0, integrate_p99_us = 0;
  double localize_p50_us = 0, localize_p99_us = 0;
  double total_p50_us = 0, total_p99_us = 0;
  double mean_error_m = 0;             // after the EKF update
  double mean_prediction_error_m = 0;  // of the (deliberately perturbed) prediction
};

Figures run(std::size_t target_points, int observations) {
  constexpr double kSpacing = 0.06;  // ~500 points per room
  est::MapParams mp;
  mp.capacity = 250'000;  // the same configured capacity for every size
  est::ObjectMap map(mp);
  const auto room0 = est::testing::l_shaped_room();
  for (int room = 0; map.size() < target_points; ++room) {
    const Eigen::Vector2d offset(12.0 * (room % 20), 6.0 * (room / 20));
    est::testing::fill_map(map, est::testing::l_shaped_room(offset), kSpacing, 0.01);
  }
  Figures f;
  f.points = map.size();

  est::RangeProfileLocalizer localizer({});
  est::testing::CameraModel camera;
  camera.columns = 640;
  std::mt19937 rng(42);
  std::normal_distribution<double> err(0.0, 0.05);
  std::vector<double> integrate_us, localize_us, total_us;
  double error_sum = 0, prediction_error_sum = 0;
  for (int i = 0; i < observations; ++i) {
    const double s = static_cast<double>(i) / observations;
    const Eigen::Vector3d truth(1.0 + 4.0 * s, 1.2 + 1.0 * s, 0.4 * std::sin(6.0 * s));
    const auto obs = est::testing::observe(room0, truth, camera, &rng);
    est::PoseEstimate predicted;
    predicted.mean = truth + Eigen::Vector3d(err(rng), err(rng), 0.2 * err(rng));
    predicted.covariance.diagonal() << 0.0025, 0.0025, 1e-4;

    const double t0 = scooter::bench::thread_cpu_us();
    const auto fix = localizer.localize(map, obs.profile, predicted);
    const double t1 = scooter::bench::thread_cpu_us();
    const auto updated = est::apply_fix_ekf(predicted, fix).pose;  // part of the cost
    // Integrated at the true pose with a typical post-fix covariance, so every size sees
    // the same clean map (independent 5 cm errors per step would smear it unrealistically).
    est::PoseEstimate at_truth{truth, Eigen::Vector3d(4e-4, 4e-4, 1e-5).asDiagonal()};
    map.integrate(obs, at_truth);
    const double t2 = scooter::bench::thread_cpu_us();
    localize_us.push_back(t1 - t0);
    integrate_us.push_back(t2 - t1);
    total_us.push_back(t2 - t0);
    error_sum += (updated.mean - truth).head<2>().norm();
    prediction_error_sum += (predicted.mean - truth).head<2>().norm();
  }
  f.integrate_p50_us = scooter::bench::percentile(integrate_us, 0.5);
  f.integrate_p99_us = scooter::bench::percentile(integrate_us, 0.99);
  f.localize_p50_us = scooter::bench::percentile(localize_us, 0.5);
  f.localize_p99_us = scooter::bench::percentile(localize_us, 0.99);
  f.total_p50_us = scooter::bench::percentile(total_us, 0.5);
  f.total_p99_us = scooter::bench::percentile(total_us, 0.99);
  f.mean_error_m = error_sum / observations;
  f.mean_prediction_error_m = prediction_error_sum / observations;
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  const int observations = argc > 1 ? std::max(10, std::atoi(argv[1])) : 200;
  std::printf(
      "map integration + range-profile localization, 640 columns, %d observations, thread CPU "
      "time\n",
      observations);
  std::printf("%9s %14s %14s %14s %14s %14s %14s %10s %10s\n", "points", "integr p50 us",
              "integr p99 us", "local p50 us", "local p99 us", "total p50 us", "total p99 us",
              "pred err m", "ekf err m");
  std::vector<Figures> all;
  for (std::size_t n : {1'000u, 10'000u, 100'000u}) {
    run(n, 10);  // warm-up
    all.push_back(run(n, observations));
    const Figures& f = all.back();
    std::printf("%9zu %14.1f %14.1f %14.1f %14.1f %14.1f %14.1f %10.4f %10.4f\n", f.points,
                f.integrate_p50_us, f.integrate_p99_us, f.localize_p50_us, f.localize_p99_us,
                f.total_p50_us, f.total_p99_us, f.mean_prediction_error_m, f.mean_error_m);
  }
  std::printf("ratio 100k/1k: total p50 %.2f, total p99 %.2f (goal <= 1.5)\n",
              all[2].total_p50_us / all[0].total_p50_us, all[2].total_p99_us / all[0].total_p99_us);
  std::printf("localize p99 at 640 columns: %.2f ms (budget 5 ms)\n",
              all[2].localize_p99_us / 1000);
  return 0;
}
