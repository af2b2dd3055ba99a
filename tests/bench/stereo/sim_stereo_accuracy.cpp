// The stereo stage on the simulator's worlds: images rendered by sim::StereoRenderer at
// poses along each world's teach route and at several pan angles, processed by the daemon's
// StereoPipeline with the configured camera, every object point compared with the true
// surfaces (sim::GroundTruth). Pose and pan are exact here, so what it measures is the
// stereo stage alone. Not a test: prints the table of docs/results.md.
//   build/dev/tests/bench/stereo/sim_stereo_accuracy [--config FILE] [--set KEY=VALUE]...
//       [--verbose] [--diagnose] [--pose X Y DEG]... [--pan DEG]... [WORLD...]
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "app/daemon_options.hpp"
#include "config/loader.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "sim/ground_truth.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

using namespace scooter;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The bars of issue 5 are on object points 1-6 m from the head; `points` counts those,
// `all_points` every object point.
struct Tally {
  long pairs = 0, columns = 0, all_points = 0, points = 0, within_3_sigma = 0, beyond_10cm = 0,
       beyond_20cm = 0;
  double error_sum = 0.0;
  long by_range[7] = {}, far_by_range[7] = {};
  void add(const Tally& o) {
    pairs += o.pairs;
    columns += o.columns;
    all_points += o.all_points;
    points += o.points;
    within_3_sigma += o.within_3_sigma;
    beyond_10cm += o.beyond_10cm;
    beyond_20cm += o.beyond_20cm;
    error_sum += o.error_sum;
    for (int i = 0; i < 7; ++i) {
      by_range[i] += o.by_range[i];
      far_by_range[i] += o.far_by_range[i];
    }
  }
};

// --diagnose: what the columns more than 20 cm off (1-6 m) are. The column's truth is the
// nearest surface its right-camera ray meets (sim::ColumnTruth), d_true its disparity.
//   beyond range: that surface is farther than max_range_m; the point exists only because
//                 some of the surface's matches passed the range test one by one
//   wrong bin:    the column's disparity is more than 1 px from d_true (a wrong match won
//                 the histogram: period shift, a nearer object's edge, a phantom)
//   sub-pixel:    within 1 px of d_true, still more than 20 cm off (bias of the fit)
struct Diagnosis {
  long beyond = 0, wrong = 0, wrong_true_voters = 0, subpixel = 0;
  long by_range[7][3] = {};
  long by_texture[6][3] = {};
  double subpixel_bias_sum = 0.0, subpixel_abs_sum = 0.0;
  long frac_locked = 0;
  // Points (1-6 m) by how many other points within 3 columns agree within 1 px, good / bad.
  long support[8][2] = {};
  // Points (1-6 m) by disparity band (8 px wide) and the voters of their disparity (count
  // of matches within 1 column and 1 px; bands 4-7, 8-15, 16-31, 32+), good / bad.
  long votes[8][4][2] = {};  // sub-pixel misses whose disparity is within 0.1 px of a whole pixel
  void print(const char* name) const {
    std::printf(
        "  %s diagnosis: beyond range %ld, wrong bin %ld (%ld with voters at the true "
        "disparity), sub-pixel %ld (mean error %+.3f px, mean |error| %.3f px, %ld of "
        "them within 0.1 px of a whole pixel)\n",
        name, beyond, wrong, wrong_true_voters, subpixel,
        subpixel > 0 ? subpixel_bias_sum / static_cast<double>(subpixel) : 0.0,
        subpixel > 0 ? subpixel_abs_sum / static_cast<double>(subpixel) : 0.0, frac_locked);
    std::printf("    neighbours within 3 columns agreeing within 1 px (good/bad):");
    for (int k = 0; k < 8; ++k) std::printf(" %d: %ld/%ld", k, support[k][0], support[k][1]);
    std::printf("\n");
    for (int b = 0; b < 8; ++b) {
      std::printf("    disparity %d-%d px, voters 4-7 / 8-15 / 16-31 / 32+ (good/bad):", 8 * b,
                  8 * b + 7);
      for (int v = 0; v < 4; ++v) std::printf(" %ld/%ld", votes[b][v][0], votes[b][v][1]);
      std::printf("\n");
    }
    for (int r = 1; r < 6; ++r)
      std::printf("    %d-%d m: beyond %ld, wrong %ld, sub-pixel %ld\n", r, r + 1, by_range[r][0],
                  by_range[r][1], by_range[r][2]);
    for (int t = 0; t < 6; ++t) {
      if (by_texture[t][0] + by_texture[t][1] + by_texture[t][2] == 0) continue;
      std::printf("    %s: beyond %ld, wrong %ld, sub-pixel %ld\n",
                  std::string(sim::texture_name(static_cast<sim::Texture>(t))).c_str(),
                  by_texture[t][0], by_texture[t][1], by_texture[t][2]);
    }
  }
};

void print_row(const char* name, const Tally& t) {
  const double n = static_cast<double>(std::max(1L, t.points));
  std::printf(
      "| %s | %ld | %ld | %.1f %% | %ld | %.1f %% | %.1f %% | %.1f %% | %.3f m |\n", name, t.pairs,
      t.all_points,
      100.0 * static_cast<double>(t.all_points) / static_cast<double>(std::max(1L, t.columns)),
      t.points, 100.0 * t.within_3_sigma / n, 100.0 * t.beyond_10cm / n, 100.0 * t.beyond_20cm / n,
      t.error_sum / n);
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_file;
  bool verbose = false;
  bool diagnose = false;
  std::vector<std::string> overrides;  // --set KEY=VALUE, as scooterd takes them
  std::vector<std::string> worlds;
  std::vector<sim::Pose2> poses;  // --pose X Y DEG: only these (diagnosis)
  std::vector<double> pans;       // --pan DEG: only these (diagnosis)
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--config") == 0 && i + 1 < argc) {
      config_file = argv[++i];
    } else if (std::strcmp(argv[i], "--pose") == 0 && i + 3 < argc) {
      poses.push_back(
          {std::atof(argv[i + 1]), std::atof(argv[i + 2]), std::atof(argv[i + 3]) * kDeg});
      i += 3;
    } else if (std::strcmp(argv[i], "--pan") == 0 && i + 1 < argc) {
      pans.push_back(std::atof(argv[++i]));
    } else if (std::strcmp(argv[i], "--verbose") == 0) {
      verbose = true;
    } else if (std::strcmp(argv[i], "--set") == 0 && i + 1 < argc) {
      overrides.emplace_back(argv[++i]);
    } else if (std::strcmp(argv[i], "--diagnose") == 0) {
      diagnose = true;
    } else if (argv[i][0] == '-') {
      std::fprintf(stderr,
                   "usage: %s [--config FILE] [--set KEY=VALUE]... [--verbose] [--diagnose] "
                   "[--pose X Y DEG]... [--pan DEG]... "
                   "[WORLD.toml...]\n",
                   argv[0]);
      return 2;
    } else {
      worlds.emplace_back(argv[i]);
    }
  }
  if (pans.empty()) pans = {-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0};
  const std::string root = SCOOTER_SOURCE_ROOT;
  if (worlds.empty()) {
    for (const char* w : {"lab", "corridor", "partition", "exploration_room"})
      worlds.push_back(root + "/sim/worlds/" + w + ".toml");
  }
  config::ConfigSources sources;
  if (!config_file.empty()) sources.file = config_file;
  sources.overrides = overrides;
  const config::Config config = config::load_config(sources);
  const app::DaemonOptions options = app::daemon_options(config);
  estimation::StereoPipeline pipeline(options.stereo);
  estimation::StereoObservation obs;
  pipeline.prepare(obs);
  cv::Mat left, right;
  sim::StereoTruth column_truth;

  std::printf(
      "| world | pairs | object points | columns with one | of them 1-6 m | within 3 sigma | "
      "> 10 cm from surface | > 20 cm | mean distance |\n|---|---|---|---|---|---|---|---|---|\n");
  Tally all;
  for (const std::string& file : worlds) {
    const sim::World world = sim::load_world(file);
    const sim::GroundTruth truth(world, sim::Phase::kTeach);
    sim::StereoRenderer renderer(world, sim::Phase::kTeach, sim::camera_model(options.stereo));
    const std::vector<sim::Surface> surfaces = world.surfaces(sim::Phase::kTeach);
    Tally t;
    Diagnosis diag;
    for (const sim::Pose2& pose : poses.empty() ? sim::route_poses(world, 0.5) : poses) {
      for (double pan_deg : pans) {
        const double pan = pan_deg * kDeg;
        renderer.render(pose, pan, left, right, &column_truth);
        if (pipeline.process(left, right, pan, 0, obs) != estimation::StereoStatus::kOk) continue;
        ++t.pairs;
        t.columns += left.cols;
        const Eigen::Rotation2Dd rot(pose.theta);
        for (const estimation::ObjectPoint& p : obs.points) {
          const Eigen::Vector2d w = Eigen::Vector2d(pose.x, pose.y) + rot * p.position;
          const double e = truth.distance_to_surface(w);
          // Mahalanobis distance to the nearest true surface point, along the error direction.
          const Eigen::Matrix2d cov =
              rot.toRotationMatrix() * p.covariance * rot.toRotationMatrix().transpose();
          const Eigen::Vector2d head =
              Eigen::Vector2d(pose.x, pose.y) + rot * options.stereo.head_offset_m;
          const double range = (w - head).norm();
          const Eigen::Vector2d ray = (w - head) / std::max(range, 1e-9);
          const double sigma_along = std::sqrt(ray.dot(cov * ray));
          ++t.all_points;
          const int bin = std::clamp(static_cast<int>(range), 0, 6);
          ++t.by_range[bin];
          t.far_by_range[bin] += e > 0.20;
          if (range < 1.0 || range >= 6.0) continue;
          ++t.points;
          t.error_sum += e;
          t.within_3_sigma += e <= 3.0 * sigma_along;
          t.beyond_10cm += e > 0.10;
          t.beyond_20cm += e > 0.20;
          if (diagnose) {
            int agree = 0;
            for (const estimation::ObjectPoint& q : obs.points) {
              if (&q != &p && std::abs(q.column - p.column) <= 3 &&
                  std::abs(q.disparity_px - p.disparity_px) <= 1.0f)
                ++agree;
            }
            ++diag.support[std::min(agree, 7)][e > 0.20 ? 1 : 0];
            int voters = 0;
            for (const auto& m : pipeline.matcher().matches()) {
              if (std::abs(m.x_right - p.column) <= 1 &&
                  std::abs(m.disparity_px - p.disparity_px) <= 1.0f &&
                  estimation::match_use(options.stereo, m.x_right, m.y, m.disparity_px) ==
                      estimation::MatchUse::kVote)
                ++voters;
            }
            const int vband = voters < 8 ? 0 : voters < 16 ? 1 : voters < 32 ? 2 : 3;
            ++diag.votes[std::clamp(static_cast<int>(p.disparity_px / 8.0f), 0, 7)][vband]
                        [e > 0.20 ? 1 : 0];
          }
          if (diagnose && e > 0.20) {
            const estimation::CameraModel& cam = options.stereo.camera;
            const sim::ColumnTruth& ct = column_truth.right[static_cast<size_t>(p.column)];
            const double fb = cam.focal_px * cam.baseline_m;
            const double d_true = std::isfinite(ct.depth_m) ? fb / ct.depth_m : 0.0;
            const double slant = std::hypot(1.0, (p.column - cam.cx_px) / cam.focal_px);
            const double true_range = std::isfinite(ct.depth_m) ? ct.depth_m * slant : 1e9;
            const double d_est = double{p.disparity_px};
            int kind = 2;
            if (true_range >= options.stereo.max_range_m) {
              kind = 0;
              ++diag.beyond;
            } else if (std::abs(d_est - d_true) > 1.0) {
              kind = 1;
              ++diag.wrong;
              bool true_voters = false;
              for (const auto& m : pipeline.matcher().matches()) {
                if (std::abs(m.x_right - p.column) > 1 ||
                    estimation::match_use(options.stereo, m.x_right, m.y, m.disparity_px) !=
                        estimation::MatchUse::kVote)
                  continue;
                true_voters |= std::abs(double{m.disparity_px} - d_true) < 0.5;
              }
              diag.wrong_true_voters += true_voters;
            } else {
              ++diag.subpixel;
              diag.subpixel_bias_sum += d_est - d_true;
              diag.subpixel_abs_sum += std::abs(d_est - d_true);
              diag.frac_locked += std::abs(d_est - std::round(d_est)) < 0.1;
            }
            ++diag.by_range[bin][kind];
            if (ct.surface >= 0)
              ++diag.by_texture[static_cast<int>(
                  surfaces[static_cast<size_t>(ct.surface)].style.texture)][kind];
            if (verbose) {
              std::printf(
                  "  miss kind %d pose (%.2f %.2f %.0f) pan %.0f col %d d_est %.2f d_true "
                  "%.2f range %.2f true %.2f err %.2f\n",
                  kind, pose.x, pose.y, pose.theta / kDeg, pan_deg, p.column, d_est, d_true, range,
                  true_range, e);
            }
          }
          if (verbose && e > 0.20 && std::getenv("SIM_STEREO_DUMP") != nullptr) {
            std::string dump = std::getenv("SIM_STEREO_DUMP");
            cv::Mat vis;
            cv::cvtColor(left, vis, cv::COLOR_GRAY2BGR);
            cv::line(vis, {p.column, 0}, {p.column, vis.rows - 1}, {0, 0, 255});
            std::printf("  dump: column %d, nearest surface's disparity in the right image %.2f\n",
                        p.column,
                        options.stereo.camera.focal_px * options.stereo.camera.baseline_m /
                            column_truth.right[static_cast<size_t>(p.column)].depth_m);
            for (const auto& m : pipeline.matcher().matches()) {
              if (std::abs(m.x_right - p.column) > 1) continue;
              std::printf("    match col %d row %d disp %.2f cost %d, costs by disparity:",
                          m.x_right, m.y, double{m.disparity_px}, m.cost);
              const int dmax =
                  std::min(options.stereo.max_disparity_px, right.cols - 3 - m.x_right);
              for (int d = options.stereo.min_disparity_px; d <= dmax; ++d)
                std::printf(" %d", estimation::EdgeStereoMatcher::reference_sad(left, right,
                                                                                m.x_right, m.y, d));
              std::printf("\n");
            }
            cv::imwrite(dump + "_left.png", vis);
            cv::imwrite(dump + "_right.png", right);
            return 0;
          }
          if (verbose && e > 0.20) {
            std::printf(
                "  outlier %s pose (%.2f %.2f %.0f deg) pan %.0f col %d disp %.2f range %.2f "
                "err %.2f sigma %.3f world (%.2f %.2f)\n",
                world.name.c_str(), pose.x, pose.y, pose.theta / kDeg, pan_deg, p.column,
                double{p.disparity_px}, range, e, sigma_along, w.x(), w.y());
          }
        }
      }
    }
    print_row(world.name.c_str(), t);
    if (diagnose) diag.print(world.name.c_str());
    if (verbose) {
      for (int i = 0; i < 7; ++i)
        std::printf("    range %d-%d m: %ld points, %ld beyond 20 cm\n", i, i + 1, t.by_range[i],
                    t.far_by_range[i]);
    }
    all.add(t);
  }
  print_row("all", all);
  return 0;
}
