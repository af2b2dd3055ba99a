// Log lines for the loop's events and figures (see event_log.hpp).
#include "app/event_log.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace scooter::app {

std::string describe(const DaemonEvent& e) {
  switch (e.kind) {
    case DaemonEvent::Kind::kHealthLost:
      return fmt::format("health lost: {} ({} in {})", to_string(e.health), to_string(e.action),
                         to_string(e.mode));
    case DaemonEvent::Kind::kHealthRegained:
      return fmt::format("health regained: {}", to_string(e.health));
    case DaemonEvent::Kind::kModeChanged:
      if (e.mode == Mode::kFault) {
        return fmt::format("mode -> FAULT ({})", to_string(e.health));
      }
      return fmt::format("mode -> {}", to_string(e.mode));
    case DaemonEvent::Kind::kEventsDropped:
      return fmt::format("{} log events dropped (queue full)", e.count);
    case DaemonEvent::Kind::kRelocalized: {
      const Relocalization& r = e.relocalization;
      using State = Relocalization::State;
      if (r.state != State::kTrusted && r.state != State::kUncertain) {
        return std::string(relocalization_message(r.state));
      }
      return fmt::format(
          "{}: x {:.3f} m, y {:.3f} m, heading {:.1f} deg, sigma {:.3f} m "
          "(from {} images, pan {:.1f} deg, {} landmarks)",
          relocalization_message(r.state), r.pose.mean(0), r.pose.mean(1),
          r.pose.mean(2) * 180.0 / 3.141592653589793, r.sigma_m, r.images,
          r.pan_rad * 180.0 / 3.141592653589793, r.inliers);
    }
    case DaemonEvent::Kind::kExploreEnded: {
      const ExploreStatus& x = e.explore;
      return fmt::format("exploration ({}) ended: {} ({}), {} images, {} steps",
                         planning::to_string(x.policy), to_string(x.stop),
                         explore_stop_message(x.stop), x.images, x.steps);
    }
  }
  return "unknown event";
}

void log_event(const DaemonEvent& e) {
  const std::string text = describe(e);
  const bool bad =
      e.kind == DaemonEvent::Kind::kHealthLost ||
      (e.kind == DaemonEvent::Kind::kRelocalized &&
       e.relocalization.state != Relocalization::State::kTrusted) ||
      e.kind == DaemonEvent::Kind::kEventsDropped ||
      (e.kind == DaemonEvent::Kind::kExploreEnded && e.explore.stop != ExploreStop::kImages &&
       e.explore.stop != ExploreStop::kSteps) ||
      (e.kind == DaemonEvent::Kind::kModeChanged &&
       (e.mode == Mode::kFault || e.mode == Mode::kEstop));
  if (bad) {
    spdlog::warn("{}", text);
  } else {
    spdlog::info("{}", text);
  }
}

std::string status_line(const DaemonStatus& s) {
  std::string line(to_string(s.mode));
  if (s.mode == Mode::kFault) line += fmt::format(": {}", to_string(s.cause));
  line += fmt::format(", {} cycles", s.cycles);
  if (s.odometry_age_ns >= 0) {
    line += fmt::format(", odometry {:.0f} ms old", static_cast<double>(s.odometry_age_ns) * 1e-6);
  } else {
    line += ", no odometry yet";
  }
  line += fmt::format(", travel {:.2f} m", s.travel_m);
  if (s.missed_goal) line += "; " + missed_goal_message(s.goal_miss_m, s.goal_tolerance_m);
  if (!s.pose_refusal.empty()) line += fmt::format(", {}", s.pose_refusal);
  return line;
}

std::string missed_goal_message(double miss_m, double tolerance_m) {
  return fmt::format(
      "repeat missed the goal: the path ended {:.3f} m from it (planning.goal_tolerance_m "
      "{:.3f})",
      miss_m, tolerance_m);
}

std::string format_stats(const rt::ExecutiveStats& s) {
  std::string out = fmt::format("{:<10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7}\n", "stage",
                                "budget_ms", "p50_ms", "p99_ms", "max_ms", "overruns", "skips");
  for (size_t i = 0; i < s.stage_count; ++i) {
    const rt::StageStats& st = s.stages[i];
    out += fmt::format("{:<10} {:>9.3f} {:>9.3f} {:>9.3f} {:>9.3f} {:>9} {:>7}\n", st.name(),
                       rt::ns_to_ms(st.budget_ns), rt::ns_to_ms(st.duration.p50_ns),
                       rt::ns_to_ms(st.duration.p99_ns), rt::ns_to_ms(st.duration.max_ns),
                       st.overruns, st.skips);
  }
  out += fmt::format(
      "cycles {}, deadline misses {}, skipped periods {}, wake-up latency p50 {:.3f} ms "
      "p99 {:.3f} ms max {:.3f} ms",
      s.cycles, s.deadline_misses, s.skipped_periods, rt::ns_to_ms(s.wake_latency.p50_ns),
      rt::ns_to_ms(s.wake_latency.p99_ns), rt::ns_to_ms(s.wake_latency.max_ns));
  return out;
}

void log_stats(const rt::ExecutiveStats& stats) {
  spdlog::info("loop statistics:\n{}", format_stats(stats));
}

}  // namespace scooter::app
