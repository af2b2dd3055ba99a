// Landmark accuracy on the simulator's worlds (issue 9): a map taught from rendered pairs along
// the world's route (landmark_setup.hpp), its reference planes, then from poses along the route
// and several pan angles, with a pose estimate off the true pose by a sample of its own
// covariance: the dense disparity, the vertical segments, the reference plane in view, its
// boundary edges and the stable landmarks. Each landmark is compared with the true point where
// the right camera's ray through its segment meets the true surfaces: in the head frame before
// and after the plane constraint (Eq. 12-13), and in the world (Eq. 14-15). Not a test: prints
// the table of docs/results.md.
//   build/dev/tests/bench/landmarks/landmark_accuracy [--config FILE] [--verbose] [WORLD...]
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "tests/bench/landmarks/landmark_setup.hpp"

using namespace scooter;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Tally {
  long pairs = 0, detected = 0, edges = 0, edges_within = 0, landmarks = 0;
  long head_before_within = 0, head_after_within = 0, world_along_within = 0, world_within = 0;
  long smaller = 0;
  double det_ratio_sum = 0.0, world_error_sum = 0.0, edge_error_sum = 0.0;
  long candidates = 0, false_match = 0, off_plane = 0, near_edge = 0, dissimilar = 0;
  void add(const Tally& o) {
    pairs += o.pairs, detected += o.detected, edges += o.edges, edges_within += o.edges_within;
    landmarks += o.landmarks, head_before_within += o.head_before_within;
    head_after_within += o.head_after_within, world_along_within += o.world_along_within;
    world_within += o.world_within, smaller += o.smaller, det_ratio_sum += o.det_ratio_sum;
    world_error_sum += o.world_error_sum, edge_error_sum += o.edge_error_sum;
    candidates += o.candidates, false_match += o.false_match, off_plane += o.off_plane;
    near_edge += o.near_edge, dissimilar += o.dissimilar;
  }
};

double mahalanobis2(const Eigen::Vector2d& e, const Eigen::Matrix2d& cov) {
  return e.dot(cov.inverse() * e);
}

// The nearest hit of a ray with the renderer's surfaces (+inf when none).
double ray_hit(const std::vector<sim::Surface>& surfaces, const Eigen::Vector2d& origin,
               const Eigen::Vector2d& dir, Eigen::Vector2d& hit) {
  double best = INFINITY;
  for (const sim::Surface& s : surfaces) {
    const Eigen::Vector2d e = s.b - s.a;
    const double denom = dir.x() * e.y() - dir.y() * e.x();
    if (std::abs(denom) < 1e-12) continue;
    const Eigen::Vector2d w = s.a - origin;
    const double t = (w.x() * e.y() - w.y() * e.x()) / denom;
    const double along = (w.x() * dir.y() - w.y() * dir.x()) / denom;
    if (t < 0.05 || along < 0.0 || along > 1.0 || t >= best) continue;
    best = t;
    hit = origin + t * dir;
  }
  return best;
}

void print_row(const char* name, const Tally& t) {
  const double n = static_cast<double>(std::max(1L, t.landmarks));
  std::printf(
      "| %s | %ld | %ld | %ld (%.0f %% within 3 sigma, mean %.3f m) | %ld | %.1f %% | %.1f %% | "
      "%.1f %% | %.1f %% | %.3f m | %.0f %% | %.2f |\n",
      name, t.pairs, t.detected, t.edges, 100.0 * t.edges_within / std::max(1L, t.edges),
      t.edge_error_sum / std::max(1L, t.edges), t.landmarks, 100.0 * t.head_before_within / n,
      100.0 * t.head_after_within / n, 100.0 * t.world_along_within / n, 100.0 * t.world_within / n,
      t.world_error_sum / n, 100.0 * t.smaller / n, t.det_ratio_sum / n);
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_file;
  bool verbose = false;
  std::vector<std::string> worlds;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--config") == 0 && i + 1 < argc) {
      config_file = argv[++i];
    } else if (std::strcmp(argv[i], "--verbose") == 0) {
      verbose = true;
    } else if (argv[i][0] == '-') {
      std::fprintf(stderr, "usage: %s [--config FILE] [--verbose] [WORLD.toml...]\n", argv[0]);
      return 2;
    } else {
      worlds.emplace_back(argv[i]);
    }
  }
  const std::string root = SCOOTER_SOURCE_ROOT;
  if (worlds.empty()) {
    for (const char* w : {"partition", "lab"})
      worlds.push_back(root + "/sim/worlds/" + w + ".toml");
  }
  config::ConfigSources sources;
  if (!config_file.empty()) sources.file = config_file;
  const config::Config config = config::load_config(sources);
  const app::DaemonOptions options = app::daemon_options(config);
  const estimation::StereoParams& stereo = options.stereo;
  const estimation::LandmarkParams params = bench::landmark_params(config);
  const estimation::ReferencePlaneParams plane_params = bench::reference_plane_params(config);
  const estimation::CameraModel& cam = stereo.camera;

  estimation::DenseDisparity dense(bench::dense_params(config), cam.width, cam.height);
  estimation::VerticalSegmentStereo segments(stereo, options.segments);
  estimation::LandmarkExtractor extractor(stereo, params);
  cv::Mat left, right;

  // The pose estimate's error: sampled from the covariance it claims.
  const double sigma_xy = 0.03, sigma_theta = 1.0 * kDeg, sigma_pan = 0.2 * kDeg;
  estimation::RobotState estimate;
  estimate.covariance = Eigen::Vector4d(sigma_xy * sigma_xy, sigma_xy * sigma_xy,
                                        sigma_theta * sigma_theta, sigma_pan * sigma_pan)
                            .asDiagonal();
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);

  std::printf(
      "| world | pairs | plane detected | boundary edges found | landmarks | head frame within 3 "
      "sigma, stereo only | after the plane (Eq. 12-13) | world, along the plane (Eq. 15) | world, "
      "2-D with the map's edges | mean world error | covariance smaller after the plane | mean "
      "det after / before |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  Tally all;
  for (const std::string& file : worlds) {
    const sim::World world = sim::load_world(file);
    sim::StereoRenderer renderer(world, sim::Phase::kTeach, sim::camera_model(stereo));
    estimation::ObjectMap map(options.map);
    bench::teach_map(world, options, renderer, map);
    const std::vector<estimation::ReferencePlane> planes =
        estimation::fit_reference_planes(map, plane_params);
    if (verbose) {
      std::printf("  %s: %zu map points, %zu reference planes\n", world.name.c_str(), map.size(),
                  planes.size());
      for (const auto& p : planes)
        std::printf("    (%.2f %.2f)-(%.2f %.2f) %d points rms %.3f blocked %d%d %d%d\n",
                    p.m1.position.x(), p.m1.position.y(), p.m2.position.x(), p.m2.position.y(),
                    p.points, p.rms_m, p.m1.blocked_positive, p.m1.blocked_negative,
                    p.m2.blocked_positive, p.m2.blocked_negative);
    }
    Tally t;
    for (const sim::Pose2& pose : sim::route_poses(world, 0.5)) {
      for (double pan_deg : {-40.0, -20.0, 0.0, 20.0, 40.0}) {
        const double pan = pan_deg * kDeg;
        estimation::MotionState truth_state(pose.x, pose.y, pose.theta, pan);
        estimate.mean =
            truth_state + Eigen::Vector4d(sigma_xy * normal(rng), sigma_xy * normal(rng),
                                          sigma_theta * normal(rng), sigma_pan * normal(rng));
        int order[8];
        const int ranked =
            estimation::rank_reference_planes(planes, estimate, stereo, params, order);
        if (ranked == 0) continue;
        renderer.render(pose, pan, left, right);
        const cv::Mat& disparity = dense.compute(left, right);
        if (segments.process(left, right, pan) != estimation::StereoStatus::kOk) continue;
        ++t.pairs;
        // The best-ranked plane that is detected with a boundary edge.
        int k = -1;
        for (int r = 0; r < ranked && k < 0; ++r) {
          const estimation::PlaneDetection& d = extractor.detect_plane(
              disparity, estimate, planes[static_cast<size_t>(order[r])], order[r]);
          if (verbose)
            std::printf("  pose (%.2f %.2f %.0f) pan %.0f plane %d: %s, %d px, edges %d/%d\n",
                        pose.x, pose.y, pose.theta / kDeg, pan_deg, order[r],
                        estimation::to_string(d.status), d.pixels, d.edge[0].found,
                        d.edge[1].found);
          if (d.status == estimation::PlaneStatus::kOk) k = order[r];
        }
        if (k < 0) continue;
        const estimation::ReferencePlane& plane = planes[static_cast<size_t>(k)];
        const estimation::PlaneDetection& det = extractor.plane();
        ++t.detected;
        // The boundary edges against the true end of the surface (nearest true endpoint to
        // the map's edge), along the plane.
        for (int e = 0; e < 2; ++e) {
          const estimation::EdgeDetection& ed = det.edge[e];
          if (!ed.found) continue;
          const Eigen::Vector2d map_edge = e == 0 ? plane.m1.position : plane.m2.position;
          Eigen::Vector2d true_edge = map_edge;
          double nearest = INFINITY;
          for (const sim::Surface& s : renderer.surfaces()) {
            for (const Eigen::Vector2d& end : {s.a, s.b}) {
              if ((end - map_edge).norm() < nearest)
                nearest = (end - map_edge).norm(), true_edge = end;
            }
          }
          const Eigen::Vector2d head_true =
              estimation::world_to_head(truth_state, true_edge, stereo.head_offset_m);
          const Eigen::Vector2d err = ed.head - head_true;
          ++t.edges;
          t.edge_error_sum += err.norm();
          if (mahalanobis2(err, ed.head_covariance + 1e-12 * Eigen::Matrix2d::Identity()) <= 9.0)
            ++t.edges_within;
          if (verbose)
            std::printf("    edge %d col %.2f sigma %.2f px, error %.3f m (%.1f sigma), rows %d\n",
                        e, ed.column_px, ed.sigma_px, err.norm(),
                        std::sqrt(mahalanobis2(err, ed.head_covariance)), ed.rows);
        }
        extractor.extract(disparity, segments, plane);
        const estimation::LandmarkStats& st = extractor.stats();
        t.candidates += st.candidates, t.false_match += st.false_match;
        t.off_plane += st.off_plane, t.near_edge += st.near_edge, t.dissimilar += st.dissimilar;
        const sim::CameraPose right_pose = renderer.camera_pose(pose, pan, sim::Eye::kRight);
        const Eigen::Vector2d fwd(std::cos(right_pose.yaw), std::sin(right_pose.yaw));
        const Eigen::Vector2d rightward(fwd.y(), -fwd.x());
        for (const estimation::ExtractedLandmark& lm : extractor.landmarks()) {
          Eigen::Vector2d truth;
          const Eigen::Vector2d dir = fwd + ((lm.column_px - cam.cx_px) / cam.focal_px) * rightward;
          if (!std::isfinite(ray_hit(renderer.surfaces(), right_pose.position, dir, truth)))
            continue;
          ++t.landmarks;
          const Eigen::Vector2d head_true =
              estimation::world_to_head(truth_state, truth, stereo.head_offset_m);
          const double before =
              mahalanobis2(lm.head_observed - head_true, lm.head_observed_covariance);
          const double after = mahalanobis2(lm.head - head_true, lm.head_covariance);
          t.head_before_within += before <= 9.0;
          t.head_after_within += after <= 9.0;
          const Eigen::Vector2d dir_plane = (plane.m2.position - plane.m1.position).normalized();
          const Eigen::Vector2d werr = lm.world - truth;
          const double along = dir_plane.dot(werr);
          const double var_along = dir_plane.dot(lm.world_covariance_rank1 * dir_plane);
          t.world_along_within += along * along <= 9.0 * var_along;
          t.world_within += mahalanobis2(werr, lm.world_covariance) <= 9.0;
          t.world_error_sum += werr.norm();
          const double det_ratio =
              lm.head_covariance.determinant() / lm.head_observed_covariance.determinant();
          t.det_ratio_sum += det_ratio;
          t.smaller +=
              lm.head_covariance.trace() < lm.head_observed_covariance.trace() && det_ratio < 1.0;
          if (verbose)
            std::printf(
                "    landmark col %.1f d %.2f: head err before %.3f m (%.1f s) after %.3f m "
                "(%.1f s), world err %.3f m along %.3f (sigma %.3f)\n",
                lm.column_px, lm.disparity_px, (lm.head_observed - head_true).norm(),
                std::sqrt(before), (lm.head - head_true).norm(), std::sqrt(after), werr.norm(),
                along, std::sqrt(var_along));
        }
      }
    }
    print_row(world.name.c_str(), t);
    std::printf(
        "    candidates %ld: false matches %ld, off the plane %ld, near an edge %ld, Eq. 11 %ld\n",
        t.candidates, t.false_match, t.off_plane, t.near_edge, t.dissimilar);
    all.add(t);
  }
  print_row("all", all);
  return 0;
}
