// The run report and the plot (see report.hpp).
#include "sim/scooter_sim/report.hpp"

#include <fmt/format.h>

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
  teach["final_error_m"] = number_or_null(t.ran, t.final_error_m);
  teach["duration_s"] = number_or_null(t.ran, t.duration_s);
  teach["collisions"] = t.ran ? Json(t.collisions) : Json(nullptr);
  teach["min_clearance_m"] = number_or_null(t.ran, t.min_clearance_m);
  teach["faults"] = t.faults;
  report["teach"] = teach;

  Json repeat;
  for (const char* key : {"reached_goal", "final_error_m", "loc_error_mean_m", "loc_error_max_m",
                          "cross_track_rms_m", "cross_track_max_m", "min_clearance_m", "collisions",
                          "path_length_m", "planned_path_length_m", "duration_s"}) {
    repeat[key] = nullptr;
  }
  repeat["faults"] = Json::array();
  report["repeat"] = repeat;

  Json gaze;
  gaze["policy"] = options.gaze;
  gaze["viewpoints"] = nullptr;
  gaze["mean_log_det_U"] = nullptr;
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

  for (const MapPointSample& m : r.teach.map) {
    cv::circle(img, px(m.x, m.y), 1, cv::Scalar(160, 60, 160), -1);
  }

  const auto draw_track = [&](auto member, const cv::Scalar& colour, int thickness) {
    const auto& tr = r.teach.trajectory;
    for (size_t i = 1; i < tr.size(); ++i) {
      const Pose2& a = tr[i - 1].*member;
      const Pose2& b = tr[i].*member;
      cv::line(img, px(a.x, a.y), px(b.x, b.y), colour, thickness, cv::LINE_AA);
    }
  };
  const cv::Scalar kTruth(40, 160, 40), kOdometry(40, 40, 220), kEstimate(220, 120, 20);
  draw_track(&TrajectorySample::odometry, kOdometry, 2);
  draw_track(&TrajectorySample::estimate, kEstimate, 2);
  draw_track(&TrajectorySample::truth, kTruth, 2);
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
    cv::putText(img, fmt::format("map points ({})", r.teach.map_points), {1030, ly + 6},
                cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  const int bar = static_cast<int>(std::lround(scale));  // 1 m
  cv::line(img, {20, ly + 40}, {20 + bar, ly + 40}, cv::Scalar(0, 0, 0), 3);
  cv::line(img, {20, ly + 34}, {20, ly + 46}, cv::Scalar(0, 0, 0), 2);
  cv::line(img, {20 + bar, ly + 34}, {20 + bar, ly + 46}, cv::Scalar(0, 0, 0), 2);
  cv::putText(img, "1 m", {30 + bar, ly + 46}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0),
              1, cv::LINE_AA);
  const std::string caption = fmt::format(
      "{}: teach {:.1f} m, localization error mean {:.3f} m max {:.3f} m, odometry final "
      "error {:.3f} m",
      world.name, r.teach.distance_m, r.teach.loc_error_mean_m, r.teach.loc_error_max_m,
      r.teach.odom_error_final_m);
  cv::putText(img, caption, {20, ly + 80}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1,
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
  for (const TrajectorySample& s : result.teach.trajectory) {
    const double error = std::hypot(s.estimate.x - s.truth.x, s.estimate.y - s.truth.y);
    const double fix_error =
        s.fix ? std::hypot(s.fix_pose.x - s.truth.x, s.fix_pose.y - s.truth.y) : 0.0;
    std::snprintf(line, sizeof line,
                  "teach,%.3f,%d,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%.4f,%.4f,%.5f,%.4f,%.4f,%.3f,%.4f,"
                  "%d,%d,%d,%.4f,%.4f,%.5f,%.4f,%.3f,%.3f,%.3f,%.4f\n",
                  s.t_s, s.mode, s.truth.x, s.truth.y, s.truth.theta, s.odometry.x, s.odometry.y,
                  s.odometry.theta, s.estimate.x, s.estimate.y, s.estimate.theta,
                  s.estimate_sigma_xy_m, error, s.clearance_m, s.pan_rad, s.fix ? 1 : 0,
                  s.fix_accepted ? 1 : 0, s.fix_applied ? 1 : 0, s.fix_pose.x, s.fix_pose.y,
                  s.fix_pose.theta, fix_error, s.fix_alpha, s.fix_similarity, s.fix_nis,
                  s.fix_sigma_xy_m);
    out += line;
  }
  return out;
}

}  // namespace scooter::sim
