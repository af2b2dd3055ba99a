// Rate-limited overrun warnings from the executive's statistics (see overrun_warner.hpp).
#include "rt/overrun_warner.hpp"

#include <spdlog/spdlog.h>

namespace scooter::rt {

std::string OverrunWarner::check(const ExecutiveStats& stats, int64_t now_ns) {
  if (!have_baseline_ || stats.cycles < baseline_.cycles) {  // first call, or stats reset
    baseline_ = stats;
    have_baseline_ = true;
    last_warning_ns_ = now_ns;
    return {};
  }
  if (now_ns < next_warning_ns_) return {};

  std::string parts;
  auto add = [&parts](const std::string& part) { parts += parts.empty() ? part : "; " + part; };
  const uint64_t misses = stats.deadline_misses - baseline_.deadline_misses;
  if (misses > 0) {
    add(fmt::format("{} deadline miss(es), {} period(s) skipped", misses,
                    stats.skipped_periods - baseline_.skipped_periods));
  }
  for (size_t i = 0; i < stats.stage_count && i < kMaxStages; ++i) {
    const StageStats& stage = stats.stages[i];
    const StageStats* before = baseline_.find(stage.name());
    const uint64_t overruns = stage.overruns - (before != nullptr ? before->overruns : 0);
    const uint64_t skips = stage.skips - (before != nullptr ? before->skips : 0);
    if (overruns > 0) {
      add(fmt::format("stage '{}' over its {:.1f} ms budget {} time(s) (max {:.1f} ms)",
                      stage.name(), ns_to_ms(stage.budget_ns), overruns,
                      ns_to_ms(stage.duration.max_ns)));
    }
    if (skips > 0) add(fmt::format("stage '{}' skipped {} time(s)", stage.name(), skips));
  }
  if (parts.empty()) return {};

  std::string message = fmt::format("rt: in the last {:.1f} s: {}",
                                    static_cast<double>(now_ns - last_warning_ns_) * 1e-9, parts);
  spdlog::warn("{}", message);
  baseline_ = stats;
  last_warning_ns_ = now_ns;
  next_warning_ns_ = now_ns + interval_ns_;
  return message;
}

}  // namespace scooter::rt
