// The run report and the plot (see report.hpp).
#include "sim/scooter_sim/report.hpp"

#include <fmt/format.h>
#include <sys/resource.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace scooter::sim {
namespace {

using Json = nlohmann::ordered_json;

Json number_or_null(bool available, double value) {
  return available && std::isfinite(value) ? Json(value) : Json(nullptr);
}

}  // namespace

Json make_report(const World& world, const LockstepOptions& options, const LockstepResult& r) {
  Json report;
  report["world"] = world.name;
  report["seed"] = options.seed;
  report["scenario"] = to_string(options.scenario);
  // DESIGN.md's example names "gaze" twice (the policy, then the section); a JSON reader keeps
  // the last, so "gaze" is the section, carrying the policy, also given as "gaze_policy".
  report["gaze_policy"] = options.gaze;
  Json injected = Json::array();
  for (const FaultEvent& e : options.faults) injected.push_back(e.spec);
  report["faults_injected"] = injected;

  const PhaseResult& t = r.teach;
  Json teach;
  teach["distance_m"] = number_or_null(t.ran, t.distance_m);
  teach["map_points"] = t.map_built ? Json(t.map_points) : Json(nullptr);
  teach["loc_error_mean_m"] = number_or_null(t.ran, t.loc_error_mean_m);
  teach["loc_error_max_m"] = number_or_null(t.ran, t.loc_error_max_m);
  teach["odom_error_final_m"] = number_or_null(t.ran, t.odom_error_final_m);
  teach["map_error_mean_m"] = number_or_null(t.map_built, t.map_error_mean_m);
  teach["stereo_pairs"] = t.map_built ? Json(t.stereo_pairs) : Json(nullptr);
  teach["map_points_pruned"] = t.map_built ? Json(t.map_points_pruned) : Json(nullptr);
  teach["localization"] = t.map_built ? Json(t.localization) : Json(nullptr);
  teach["fixes"] = t.map_built ? Json(t.fixes) : Json(nullptr);
  teach["fixes_applied"] = t.map_built ? Json(t.fixes_applied) : Json(nullptr);
  teach["fixes_held_back"] = t.map_built ? Json(t.fixes_held_back) : Json(nullptr);
  teach["final_error_m"] = number_or_null(t.ran, t.final_error_m);
  teach["duration_s"] = number_or_null(t.ran, t.duration_s);
  teach["collisions"] = t.ran ? Json(t.collisions) : Json(nullptr);
  teach["min_clearance_m"] = number_or_null(t.ran, t.min_clearance_m);
  teach["faults"] = t.faults;
  report["teach"] = teach;

  const PhaseResult& rp = r.repeat;
  Json repeat;
  repeat["reached_goal"] = rp.ran ? Json(rp.reached_goal) : Json(nullptr);
  repeat["final_error_m"] = number_or_null(rp.ran, rp.final_error_m);
  repeat["loc_error_mean_m"] = number_or_null(rp.ran, rp.loc_error_mean_m);
  repeat["loc_error_max_m"] = number_or_null(rp.ran, rp.loc_error_max_m);
  repeat["cross_track_rms_m"] = number_or_null(rp.ran, rp.cross_track_rms_m);
  repeat["cross_track_max_m"] = number_or_null(rp.ran, rp.cross_track_max_m);
  repeat["min_clearance_m"] = number_or_null(rp.ran, rp.min_clearance_m);
  repeat["collisions"] = rp.ran ? Json(rp.collisions) : Json(nullptr);
  repeat["path_length_m"] = number_or_null(rp.ran, rp.distance_m);
  repeat["planned_path_length_m"] = number_or_null(rp.ran, rp.planned_path_length_m);
  repeat["duration_s"] = number_or_null(rp.ran, rp.duration_s);
  repeat["plan_status"] = rp.ran ? Json(rp.plan_status) : Json(nullptr);
  repeat["odom_error_final_m"] = number_or_null(rp.ran, rp.odom_error_final_m);
  repeat["fixes"] = rp.ran ? Json(rp.fixes) : Json(nullptr);
  repeat["fixes_held_back"] = rp.ran ? Json(rp.fixes_held_back) : Json(nullptr);
  repeat["replans"] = rp.ran ? Json(rp.replans) : Json(nullptr);
  repeat["replans_failed"] = rp.ran ? Json(rp.replans_failed) : Json(nullptr);
  repeat["faults"] = rp.faults;
  report["repeat"] = repeat;

  Json gaze;
  gaze["policy"] = options.gaze;
  gaze["viewpoints"] = rp.ran ? Json(r.gaze.size()) : Json(nullptr);
  {
    // Kidono et al. Tables 1-2: the predicted |U| of the chosen pan against a forward camera.
    double sum = 0.0, sum_forward = 0.0;
    size_t finite = 0, lower = 0, compared = 0;
    Json per = Json::array();
    for (const GazeSample& g : r.gaze) {
      if (std::isfinite(g.log_det_u)) {
        sum += g.log_det_u;
        ++finite;
      }
      if (std::isfinite(g.log_det_u) || std::isfinite(g.log_det_u_forward)) {
        ++compared;
        if (g.log_det_u < g.log_det_u_forward - 1e-9) ++lower;
        if (std::isfinite(g.log_det_u_forward)) sum_forward += g.log_det_u_forward;
      }
      Json v;
      v["t_s"] = g.t_s;
      v["x"] = g.viewpoint.x;
      v["y"] = g.viewpoint.y;
      v["pan_deg"] = g.pan_rad * 180.0 / 3.141592653589793;
      v["log_det_U"] = std::isfinite(g.log_det_u) ? Json(g.log_det_u) : Json(nullptr);
      v["log_det_U_forward"] =
          std::isfinite(g.log_det_u_forward) ? Json(g.log_det_u_forward) : Json(nullptr);
      v["points_in_view"] = g.points_in_view;
      v["rule"] = g.rule;
      // Kidono et al. Table 2: the fix at this viewpoint, S* = S(i*, phi*(i*)), S-bar and
      // alpha = (S-bar - S*) / sigma (Eq. 17); null when no fix was computed there.
      v["S_star"] = g.fix ? Json(g.similarity) : Json(nullptr);
      v["S_bar"] = g.fix ? Json(g.mean_similarity) : Json(nullptr);
      v["alpha"] = g.fix ? Json(g.alpha) : Json(nullptr);
      per.push_back(v);
    }
    gaze["mean_log_det_U"] =
        rp.ran && finite > 0 ? Json(sum / static_cast<double>(finite)) : Json(nullptr);
    gaze["lower_than_forward"] =
        rp.ran && compared > 0 ? Json(static_cast<double>(lower) / compared) : Json(nullptr);
    gaze["per_viewpoint"] = per;
  }
  report["gaze"] = gaze;

  Json timing;
  timing["clock"] = options.real_stage_timing ? "real" : "virtual";
  timing["cycles"] = r.cycles;
  timing["deadline_misses"] = r.deadline_misses;
  Json stages = Json::object();
  for (const StageTiming& s : r.stages) {
    Json st;
    st["budget_ms"] = s.budget_ms;
    st["p50_ms"] = s.p50_ms ? Json(*s.p50_ms) : Json(nullptr);
    st["p99_ms"] = s.p99_ms ? Json(*s.p99_ms) : Json(nullptr);
    st["max_ms"] = s.max_ms ? Json(*s.max_ms) : Json(nullptr);
    st["overruns"] = s.overruns;
    stages[s.name] = st;
  }
  timing["stages"] = stages;
  report["timing"] = timing;

  // Issue 8's memory budget: the peak resident set size of this process (the daemon's core and
  // the simulated scooter together; scooterd's own is in `scooterctl stats`). It varies from
  // run to run, so, like the stage durations, only with --timing real: the virtual-clock
  // report stays byte-identical for the same world, seed and configuration.
  Json process;
  rusage usage{};
  const bool measured = options.real_stage_timing && getrusage(RUSAGE_SELF, &usage) == 0;
  process["peak_rss_mb"] =
      measured ? Json(static_cast<double>(usage.ru_maxrss) / 1024.0) : Json(nullptr);
  report["process"] = process;
  // Landmarks (issue 9): null where the run used none (landmarks.enabled false, no repeat).
  // stops: the stop-and-go stops of sec. 5 (0 with landmarks.stop_and_go false).
  Json landmarks;
  const LandmarkRunResult* lm = r.landmarks ? &*r.landmarks : nullptr;
  const auto count = [&](uint64_t v) { return lm != nullptr ? Json(v) : Json(nullptr); };
  landmarks["enabled"] = lm != nullptr;
  landmarks["extracted"] = count(lm != nullptr ? lm->extracted : 0);
  landmarks["used_per_fix_mean"] =
      lm != nullptr && lm->fixes > 0
          ? Json(static_cast<double>(lm->used) / static_cast<double>(lm->fixes))
          : Json(nullptr);
  landmarks["stops"] = count(lm != nullptr ? lm->stops : 0);
  landmarks["stop_and_go"] = lm != nullptr ? Json(lm->stop_and_go) : Json(nullptr);
  landmarks["stop_timeouts"] = count(lm != nullptr ? lm->stop_timeouts : 0);
  landmarks["extractions"] = count(lm != nullptr ? lm->extractions : 0);
  Json triggers;
  triggers["no_landmarks"] = count(lm != nullptr ? lm->trigger_no_landmarks : 0);
  triggers["edge_near"] = count(lm != nullptr ? lm->trigger_edge_near : 0);
  triggers["gaze_angle"] = count(lm != nullptr ? lm->trigger_gaze_angle : 0);
  landmarks["triggers"] = triggers;
  landmarks["pairs"] = count(lm != nullptr ? lm->pairs : 0);
  landmarks["planes_detected"] = count(lm != nullptr ? lm->planes : 0);
  landmarks["reobserved"] = count(lm != nullptr ? lm->reobserved : 0);
  landmarks["used"] = count(lm != nullptr ? lm->used : 0);
  landmarks["gated"] = count(lm != nullptr ? lm->gated : 0);
  landmarks["fixes"] = count(lm != nullptr ? lm->fixes : 0);
  landmarks["deferred"] = count(lm != nullptr ? lm->deferred : 0);
  landmarks["stale"] = count(lm != nullptr ? lm->stale : 0);
  landmarks["stored"] = count(lm != nullptr ? lm->stored : 0);
  landmarks["nis_mean"] = number_or_null(lm != nullptr && lm->used > 0, lm ? lm->nis_mean : 0.0);
  report["landmarks"] = landmarks;
  report["relocalize"] = relocalize_section(r.relocalize ? &*r.relocalize : nullptr);
  report["explore"] = explore_section(r.explore ? &*r.explore : nullptr);
  return report;
}

std::vector<uint8_t> render_plot(const World& world, const LockstepResult& r) {
  // World bounds from the surfaces and trajectories.
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0;
  double x1 = -x0, y1 = -x0;
  const auto grow = [&](double x, double y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  };
  const std::vector<Surface> surfaces = world.surfaces(Phase::kTeach);
  for (const Surface& s : surfaces) {
    grow(s.a.x(), s.a.y());
    grow(s.b.x(), s.b.y());
  }
  for (const auto& p : world.route) grow(p.x(), p.y());
  for (const auto& s : r.teach.trajectory) grow(s.truth.x, s.truth.y);
  for (const auto& s : r.repeat.trajectory) grow(s.truth.x, s.truth.y);
  if (!std::isfinite(x0)) x0 = y0 = 0, x1 = y1 = 1;
  const double margin = 0.5;
  x0 -= margin, y0 -= margin, x1 += margin, y1 += margin;
  const int width = 1200;
  const double scale = width / (x1 - x0);  // px per m
  const int plot_height = static_cast<int>(std::ceil((y1 - y0) * scale));
  const int legend_height = 110;
  cv::Mat img(plot_height + legend_height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto px = [&](double x, double y) {
    return cv::Point(static_cast<int>(std::lround((x - x0) * scale)),
                     static_cast<int>(std::lround((y1 - y) * scale)));
  };

  for (const Surface& s : surfaces) {
    const bool box = s.box >= 0;
    cv::line(img, px(s.a.x(), s.a.y()), px(s.b.x(), s.b.y()),
             box ? cv::Scalar(90, 90, 90) : cv::Scalar(0, 0, 0), box ? 3 : 4, cv::LINE_AA);
  }
  for (size_t i = 0; i + 1 < world.route.size(); ++i) {
    cv::line(img, px(world.route[i].x(), world.route[i].y()),
             px(world.route[i + 1].x(), world.route[i + 1].y()), cv::Scalar(200, 200, 200), 1,
             cv::LINE_AA);
  }
  for (const auto& p : world.route)
    cv::circle(img, px(p.x(), p.y()), 4, cv::Scalar(180, 180, 180), -1);
  // Boxes moved between teach and repeat: where they are in repeat, dashed orange.
  if (r.repeat.ran) {
    for (const Surface& s : world.surfaces(Phase::kRepeat)) {
      if (s.box < 0) continue;
      bool moved = false;
      for (const auto& m : world.moves) moved = moved || m.box == s.box;
      if (!moved) continue;
      const Eigen::Vector2d d = s.b - s.a;
      const int dashes = std::max(1, static_cast<int>(d.norm() / 0.1));
      for (int k = 0; k < dashes; k += 2) {
        const Eigen::Vector2d a = s.a + d * (static_cast<double>(k) / dashes);
        const Eigen::Vector2d b = s.a + d * (static_cast<double>(k + 1) / dashes);
        cv::line(img, px(a.x(), a.y()), px(b.x(), b.y()), cv::Scalar(0, 140, 255), 3, cv::LINE_AA);
      }
    }
  }

  // Map points with their 3-sigma ellipses (Kidono et al. Fig. 9).
  for (const MapPointSample& m : r.teach.map) {
    const Eigen::Matrix2d cov = (Eigen::Matrix2d() << m.cxx, m.cxy, m.cxy, m.cyy).finished();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    if (eig.info() == Eigen::Success && eig.eigenvalues().minCoeff() > 0.0) {
      const double a = 3.0 * std::sqrt(eig.eigenvalues()(1)) * scale;
      const double b = 3.0 * std::sqrt(eig.eigenvalues()(0)) * scale;
      const Eigen::Vector2d major = eig.eigenvectors().col(1);
      // Image y points down: the angle flips sign.
      const double angle = -std::atan2(major.y(), major.x()) * 180.0 / 3.141592653589793;
      if (a >= 1.5) {
        cv::ellipse(img, px(m.x, m.y),
                    cv::Size(static_cast<int>(std::lround(a)),
                             std::max(1, static_cast<int>(std::lround(b)))),
                    angle, 0, 360, cv::Scalar(215, 170, 215), 1, cv::LINE_AA);
      }
    }
  }
  for (const MapPointSample& m : r.teach.map) {
    cv::circle(img, px(m.x, m.y), 1, cv::Scalar(160, 60, 160), -1);
  }

  const auto draw_track = [&](auto member, const cv::Scalar& colour, int thickness,
                              const std::vector<TrajectorySample>& tr) {
    for (size_t i = 1; i < tr.size(); ++i) {
      const Pose2& a = tr[i - 1].*member;
      const Pose2& b = tr[i].*member;
      cv::line(img, px(a.x, a.y), px(b.x, b.y), colour, thickness, cv::LINE_AA);
    }
  };
  const cv::Scalar kTruth(40, 160, 40), kOdometry(40, 40, 220), kEstimate(220, 120, 20);
  const cv::Scalar kPlanned(0, 140, 255), kRepeatTruth(20, 90, 20), kGaze(150, 0, 150);
  draw_track(&TrajectorySample::odometry, kOdometry, 2, r.teach.trajectory);
  draw_track(&TrajectorySample::estimate, kEstimate, 2, r.teach.trajectory);
  draw_track(&TrajectorySample::truth, kTruth, 2, r.teach.trajectory);
  // Repeat: the planned lines and arcs, the driven path, and the gaze at each viewpoint.
  for (size_t i = 1; i < r.planned_path.size(); ++i) {
    const Pose2& a = r.planned_path[i - 1];
    const Pose2& b = r.planned_path[i];
    cv::line(img, px(a.x, a.y), px(b.x, b.y), kPlanned, 4, cv::LINE_AA);
  }
  draw_track(&TrajectorySample::estimate, kEstimate, 1, r.repeat.trajectory);
  draw_track(&TrajectorySample::truth, kRepeatTruth, 2, r.repeat.trajectory);
  for (const GazeSample& g : r.gaze) {
    const double a = g.viewpoint.theta + g.pan_rad;
    const double len = 0.6;
    cv::arrowedLine(img, px(g.viewpoint.x, g.viewpoint.y),
                    px(g.viewpoint.x + len * std::cos(a), g.viewpoint.y + len * std::sin(a)), kGaze,
                    1, cv::LINE_AA, 0, 0.25);
  }
  if (!world.route.empty()) {
    cv::circle(img, px(world.route.front().x(), world.route.front().y()), 8, kTruth, 2);
    cv::drawMarker(img, px(world.goal.x(), world.goal.y()), cv::Scalar(0, 0, 0),
                   cv::MARKER_TILTED_CROSS, 18, 2);
  }

  // Legend and scale bar below the plot.
  const int ly = plot_height + 20;
  const auto entry = [&](int x, const cv::Scalar& colour, const std::string& text) {
    cv::line(img, {x, ly}, {x + 40, ly}, colour, 3, cv::LINE_AA);
    cv::putText(img, text, {x + 50, ly + 6}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  };
  entry(20, kTruth, "true path");
  entry(260, kOdometry, "odometry only");
  entry(520, kEstimate, "estimate");
  entry(760, cv::Scalar(0, 0, 0), "walls / boxes (grey)");
  if (r.teach.map_built) {
    cv::circle(img, {1020, ly}, 4, cv::Scalar(160, 60, 160), -1);
    cv::putText(img, fmt::format("map ({})", r.teach.map_points), {1030, ly + 6},
                cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  const int bar = static_cast<int>(std::lround(scale));  // 1 m
  cv::line(img, {20, ly + 40}, {20 + bar, ly + 40}, cv::Scalar(0, 0, 0), 3);
  cv::line(img, {20, ly + 34}, {20, ly + 46}, cv::Scalar(0, 0, 0), 2);
  cv::line(img, {20 + bar, ly + 34}, {20 + bar, ly + 46}, cv::Scalar(0, 0, 0), 2);
  cv::putText(img, "1 m", {30 + bar, ly + 46}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0),
              1, cv::LINE_AA);
  if (r.repeat.ran) {
    const auto entry2 = [&](int x, const cv::Scalar& colour, const std::string& text) {
      cv::line(img, {x, ly + 40}, {x + 40, ly + 40}, colour, 3, cv::LINE_AA);
      cv::putText(img, text, {x + 50, ly + 46}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0),
                  1, cv::LINE_AA);
    };
    entry2(260, kPlanned, "planned (repeat)");
    entry2(520, kRepeatTruth, "driven (repeat)");
    entry2(760, kGaze, "gaze at viewpoints");
  }
  std::string caption = fmt::format(
      "{}: teach {:.1f} m, loc. error mean {:.3f} m max {:.3f} m, odometry final {:.3f} m",
      world.name, r.teach.distance_m, r.teach.loc_error_mean_m, r.teach.loc_error_max_m,
      r.teach.odom_error_final_m);
  if (r.repeat.ran) {
    caption += fmt::format("; repeat {} ({:.2f} m off), cross-track rms {:.3f} m",
                           r.repeat.reached_goal ? "arrived" : "did not arrive",
                           r.repeat.final_error_m, r.repeat.cross_track_rms_m);
  }
  cv::putText(img, caption, {20, ly + 80}, cv::FONT_HERSHEY_SIMPLEX, 0.47, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  std::vector<uint8_t> png;
  cv::imencode(".png", img, png);
  return png;
}

std::string trace_csv(const LockstepResult& result) {
  std::string out =
      "phase,t_s,mode,true_x,true_y,true_theta,odom_x,odom_y,odom_theta,est_x,est_y,est_theta,"
      "est_sigma_xy_m,loc_error_m,clearance_m,pan_rad,fix,fix_accepted,fix_applied,fix_x,fix_y,"
      "fix_theta,fix_error_m,fix_alpha,fix_similarity,fix_nis,fix_sigma_xy_m\n";
  char line[512];
  auto phase_lines = [&](const char* phase, const PhaseResult& r) {
    for (const TrajectorySample& s : r.trajectory) {
      const double error = std::hypot(s.estimate.x - s.truth.x, s.estimate.y - s.truth.y);
      const double fix_error =
          s.fix ? std::hypot(s.fix_pose.x - s.truth.x, s.fix_pose.y - s.truth.y) : 0.0;
      std::snprintf(line, sizeof line,
                    "%s,%.3f,%d,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%.4f,%.4f,%.3f,%.4f,"
                    "%d,%d,%d,%.4f,%.4f,%.5f,%.4f,%.3f,%.3f,%.3f,%.4f\n",
                    phase, s.t_s, s.mode, s.truth.x, s.truth.y, s.truth.theta, s.odometry.x,
                    s.odometry.y, s.odometry.theta, s.estimate.x, s.estimate.y, s.estimate.theta,
                    s.estimate_sigma_xy_m, error, s.clearance_m, s.pan_rad, s.fix ? 1 : 0,
                    s.fix_accepted ? 1 : 0, s.fix_applied ? 1 : 0, s.fix_pose.x, s.fix_pose.y,
                    s.fix_pose.theta, fix_error, s.fix_alpha, s.fix_similarity, s.fix_nis,
                    s.fix_sigma_xy_m);
      out += line;
    }
  };
  phase_lines("teach", result.teach);
  phase_lines("repeat", result.repeat);
  return out;
}

}  // namespace scooter::sim
