// Range-profile localization alone on the simulator's worlds: the teach route driven at
// 2.5 cm per observation with the head sweeping, the map built at the true poses (so the
// map is as good as stereo makes it), and every observation localized against the map of
// the observations before it, with the true pose (plus an offset drawn from the prior) as
// the prediction. Prints the fix errors and how consistent the fix covariance is with them
// (NIS of the fix error: mean 3 for a consistent 3-dof covariance). Not a test.
//   build/dev/tests/bench/map/sim_localization_accuracy [--config FILE] [--set K=V]...
//       [--prior-sigma M] [--verbose] [WORLD.toml...]
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "app/daemon_options.hpp"
#include "config/loader.hpp"
#include "estimation/object_map.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "sim/ground_truth.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

using namespace scooter;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Sample {
  Eigen::Vector3d pose;
  double pan;
};

// The route at `step` metres per observation, heading along the leg; the head sweeps
// +-60 deg at 25 deg/s (sim/person.hpp) at 0.5 m/s.
std::vector<Sample> route_samples(const sim::World& world, double step, bool sweep) {
  std::vector<Sample> out;
  double phase = 0.0;
  const double pan_step = 25.0 * kDeg * step / 0.5;
  const double limit = 60.0 * kDeg;
  for (size_t i = 0; i + 1 < world.route.size(); ++i) {
    const Eigen::Vector2d a = world.route[i], b = world.route[i + 1];
    const double length = (b - a).norm();
    const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
    for (double s = 0.0; s < length; s += step) {
      const Eigen::Vector2d p = a + (b - a) * (s / length);
      phase = std::fmod(phase + pan_step, 4.0 * limit);
      const double pan = !sweep ? 0.0 : phase < 2.0 * limit ? phase - limit : 3.0 * limit - phase;
      out.push_back({Eigen::Vector3d(p.x(), p.y(), heading), pan});
    }
  }
  return out;
}

// Range from `from` along `bearing` to the nearest true surface (the floor plan), or inf.
double true_range(const sim::GroundTruth& truth, const Eigen::Vector2d& from, double bearing) {
  const Eigen::Vector2d d(std::cos(bearing), std::sin(bearing));
  double best = std::numeric_limits<double>::infinity();
  for (const sim::Surface& s : truth.surfaces()) {
    const Eigen::Vector2d e = s.b - s.a;
    Eigen::Matrix2d m;
    m << d, -e;
    if (std::abs(m.determinant()) < 1e-12) continue;
    const Eigen::Vector2d tu = m.inverse() * (s.a - from);
    if (tu(0) > 0.0 && tu(1) >= 0.0 && tu(1) <= 1.0) best = std::min(best, tu(0));
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  config::ConfigSources sources;
  bool verbose = false;
  double prior_sigma = 0.03;
  std::vector<std::string> worlds;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--config") == 0 && i + 1 < argc) {
      sources.file = argv[++i];
    } else if (std::strcmp(argv[i], "--set") == 0 && i + 1 < argc) {
      sources.overrides.emplace_back(argv[++i]);
    } else if (std::strcmp(argv[i], "--prior-sigma") == 0 && i + 1 < argc) {
      prior_sigma = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--verbose") == 0) {
      verbose = true;
    } else if (argv[i][0] == '-') {
      std::fprintf(stderr,
                   "usage: %s [--config FILE] [--set KEY=VALUE]... [--prior-sigma M] [--verbose] "
                   "[WORLD.toml...]\n",
                   argv[0]);
      return 2;
    } else {
      worlds.emplace_back(argv[i]);
    }
  }
  const std::string root = SCOOTER_SOURCE_ROOT;
  if (worlds.empty()) {
    for (const char* w : {"lab", "corridor", "partition", "exploration_room"})
      worlds.push_back(root + "/sim/worlds/" + w + ".toml");
  }
  const config::Config config = config::load_config(sources);
  const app::DaemonOptions options = app::daemon_options(config);
  estimation::StereoPipeline pipeline(options.stereo);
  estimation::StereoObservation obs;
  pipeline.prepare(obs);
  estimation::LocalizerParams localizer_params = options.localizer;
  // Parameters without a config key, for experiments.
  if (const char* v = std::getenv("LOC_SURFACE_TOLERANCE_M"))
    localizer_params.surface_tolerance_m = std::atof(v);
  if (const char* v = std::getenv("LOC_POINT_GAP_M")) localizer_params.point_gap_m = std::atof(v);
  estimation::RangeProfileLocalizer localizer(localizer_params);
  cv::Mat left, right;
  std::mt19937 rng(1);
  std::normal_distribution<double> normal;

  std::printf(
      "prior sigma %.3f m / %.2f deg\n| world | fixes | valid columns | error mean | error p90 | "
      "heading error mean | along-track bias | cross-track bias | NIS mean | NIS > 7.8 | "
      "fix sigma xy mean |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
      prior_sigma, prior_sigma / 0.03);
  for (const std::string& file : worlds) {
    const sim::World world = sim::load_world(file);
    sim::StereoRenderer renderer(world, sim::Phase::kTeach, sim::camera_model(options.stereo));
    estimation::ObjectMap map(options.map);
    const sim::GroundTruth ground(world, sim::Phase::kTeach);
    double obs_signed = 0.0, obs_abs = 0.0, map_signed = 0.0, map_abs = 0.0;
    long obs_n = 0, map_n = 0;
    const bool sweep = world.teach_pan == sim::PanMode::kSweep;
    std::vector<double> errors;
    std::vector<double> disparity_abs;
    double heading_sum = 0.0, along_sum = 0.0, cross_sum = 0.0, nis_sum = 0.0, sigma_sum = 0.0;
    long valid_sum = 0, nis_over = 0, fixes = 0;
    for (const Sample& s : route_samples(world, 0.025, sweep)) {
      renderer.render({s.pose.x(), s.pose.y(), s.pose.z()}, s.pan, left, right);
      if (pipeline.process(left, right, s.pan, 0, obs) != estimation::StereoStatus::kOk) continue;
      estimation::PoseEstimate truth{s.pose, Eigen::Matrix3d::Zero()};
      truth.covariance.diagonal() << 1e-6, 1e-6, 1e-8;
      {
        // Observed and map-predicted profiles against the true one (valid columns).
        const Eigen::Vector2d camera =
            s.pose.head<2>() + Eigen::Rotation2Dd(s.pose.z()) * obs.profile.origin;
        std::vector<double> predicted_ranges;
        if (map.size() > 0)
          predicted_ranges =
              localizer.predicted_profile(map, camera, s.pose.z(), obs.profile.bearing_rad);
        for (size_t k = 0; k < obs.profile.bearing_rad.size(); ++k) {
          if (!obs.profile.valid[k]) continue;
          const double t = true_range(ground, camera, s.pose.z() + obs.profile.bearing_rad[k]);
          if (!std::isfinite(t) || t > 6.0) continue;
          const double r = obs.profile.range_m[k] - t;
          if (std::abs(r) < 0.5) {
            // Disparity-space error (depth = range cos beta, beta off the optical axis).
            const double cos_beta = std::cos(obs.profile.bearing_rad[k] - s.pan);
            const double fb = options.stereo.camera.focal_px * options.stereo.camera.baseline_m;
            const double ed = fb / cos_beta * (1.0 / obs.profile.range_m[k] - 1.0 / t);
            disparity_abs.push_back(std::abs(ed));
            obs_signed += r;
            obs_abs += std::abs(r);
            ++obs_n;
          }
          if (!predicted_ranges.empty() && predicted_ranges[k] < 5.99) {
            const double q = predicted_ranges[k] - t;
            if (std::abs(q) < 0.5) {
              map_signed += q;
              map_abs += std::abs(q);
              ++map_n;
            }
          }
        }
      }
      if (map.size() > 0) {
        estimation::PoseEstimate predicted;
        const double theta_sigma = prior_sigma / 0.03 * kDeg;
        predicted.covariance.setZero();
        predicted.covariance.diagonal() << prior_sigma * prior_sigma, prior_sigma * prior_sigma,
            theta_sigma * theta_sigma;
        predicted.mean =
            s.pose + Eigen::Vector3d(prior_sigma * normal(rng), prior_sigma * normal(rng),
                                     theta_sigma * normal(rng));
        const estimation::LocalizationFix fix = localizer.localize(map, obs.profile, predicted);
        if (fix.valid) {
          ++fixes;
          Eigen::Vector3d e = fix.pose - s.pose;
          e.z() = estimation::wrap_angle(e.z());
          const Eigen::Vector2d fwd(std::cos(s.pose.z()), std::sin(s.pose.z()));
          const Eigen::Vector2d lat(-fwd.y(), fwd.x());
          errors.push_back(e.head<2>().norm());
          heading_sum += std::abs(e.z());
          along_sum += fwd.dot(e.head<2>());
          cross_sum += lat.dot(e.head<2>());
          const double nis = e.dot(fix.measurement_covariance.ldlt().solve(e));
          nis_sum += nis;
          nis_over += nis > 7.81;
          sigma_sum += std::sqrt(fix.measurement_covariance.topLeftCorner<2, 2>().trace() / 2);
          long valid = 0;
          for (bool v : obs.profile.valid) valid += v;
          valid_sum += valid;
          if (verbose) {
            std::printf(
                "  (%.2f %.2f %.1f) pan %.0f: error %.3f m (%.3f, %.3f) %.2f deg, alpha %.2f, "
                "sigma (%.3f %.3f %.2f deg), NIS %.1f, valid %ld\n",
                s.pose.x(), s.pose.y(), s.pose.z() / kDeg, s.pan / kDeg, e.head<2>().norm(), e.x(),
                e.y(), e.z() / kDeg, fix.alpha, std::sqrt(fix.measurement_covariance(0, 0)),
                std::sqrt(fix.measurement_covariance(1, 1)),
                std::sqrt(fix.measurement_covariance(2, 2)) / kDeg, nis, valid);
          }
        }
      }
      map.integrate(obs, truth);
    }
    std::sort(errors.begin(), errors.end());
    const double n = static_cast<double>(std::max(1L, fixes));
    double mean = 0.0;
    for (double e : errors) mean += e;
    std::printf(
        "| %s | %ld | %.0f | %.3f m | %.3f m | %.2f deg | %+.3f m | %+.3f m | %.1f | "
        "%.0f %% | %.3f m |\n",
        world.name.c_str(), fixes, valid_sum / n, mean / n,
        errors.empty() ? 0.0 : errors[errors.size() * 9 / 10], heading_sum / n / kDeg,
        along_sum / n, cross_sum / n, nis_sum / n, 100.0 * nis_over / n, sigma_sum / n);
    std::printf(
        "    observed - true range: mean %+.4f abs %.4f (%ld); map profile - true: mean "
        "%+.4f abs %.4f (%ld)\n",
        obs_signed / std::max(1L, obs_n), obs_abs / std::max(1L, obs_n), obs_n,
        map_signed / std::max(1L, map_n), map_abs / std::max(1L, map_n), map_n);
    std::sort(disparity_abs.begin(), disparity_abs.end());
    if (!disparity_abs.empty()) {
      // 1.4826 x median |e| estimates the standard deviation of the bulk without the outliers.
      std::printf("    observed disparity error: 1.4826 MAD %.3f px, p90 %.3f px, p99 %.3f px\n",
                  1.4826 * disparity_abs[disparity_abs.size() / 2],
                  disparity_abs[disparity_abs.size() * 9 / 10],
                  disparity_abs[disparity_abs.size() * 99 / 100]);
    }
  }
  return 0;
}
