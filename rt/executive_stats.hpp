// What the executive measured, as a fixed-size value that can be copied without
// allocating and handed to other threads (scooterctl stats, the simulator's report).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "rt/histogram.hpp"

namespace scooter::rt {

inline constexpr size_t kMaxStages = 16;
inline constexpr size_t kMaxStageNameLength = 31;

struct StageStats {
  std::array<char, kMaxStageNameLength + 1> name_chars{};  // NUL-terminated
  int64_t budget_ns = 0;
  bool critical = false;
  uint64_t runs = 0;
  uint64_t skips = 0;     // cycles it was skipped because the cycle ran past its budget
  uint64_t overruns = 0;  // runs that took longer than the stage's budget
  LatencySummary duration;

  std::string_view name() const { return name_chars.data(); }
};

struct ExecutiveStats {
  int64_t period_ns = 0;
  int64_t cycle_budget_ns = 0;
  uint64_t cycles = 0;
  // Cycles that ended after the next release time (the following cycle could not start
  // on time). Each one drops the release times it overran: skipped_periods.
  uint64_t deadline_misses = 0;
  uint64_t skipped_periods = 0;
  uint32_t consecutive_deadline_misses = 0;
  uint64_t late_cycles = 0;       // cycles that went past the cycle budget
  LatencySummary wake_latency;    // actual wake-up minus release time; stddev = jitter
  LatencySummary period;          // between consecutive wake-ups
  LatencySummary cycle_duration;  // wake-up to the end of the last stage
  size_t stage_count = 0;
  std::array<StageStats, kMaxStages> stages{};

  // nullptr when no stage has that name.
  const StageStats* find(std::string_view name) const {
    for (size_t i = 0; i < stage_count; ++i) {
      if (stages[i].name() == name) return &stages[i];
    }
    return nullptr;
  }
};

inline double ns_to_ms(int64_t ns) {
  return static_cast<double>(ns) * 1e-6;
}
inline double ns_to_ms(double ns) {
  return ns * 1e-6;
}

}  // namespace scooter::rt
