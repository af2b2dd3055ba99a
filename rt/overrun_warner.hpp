// Overrun warnings without logging in the loop: a non-RT thread hands the executive's
// published statistics to an OverrunWarner, which logs at most one warning per
// interval (1 s by default) summing up the deadline misses, skipped periods, stage
// overruns and skips since the last one (STYLE.md: warn at most once a second).
#pragma once

#include <cstdint>
#include <string>

#include "rt/executive_stats.hpp"

namespace scooter::rt {

class OverrunWarner {
 public:
  explicit OverrunWarner(int64_t interval_ns = 1'000'000'000) : interval_ns_(interval_ns) {}

  // Logs (spdlog::warn) what grew since the last warning, if anything did and the
  // interval has passed; what is held back is counted into the next warning.
  // Returns the message logged, or an empty string.
  std::string check(const ExecutiveStats& stats, int64_t now_ns);

 private:
  int64_t interval_ns_;
  int64_t next_warning_ns_ = INT64_MIN;
  int64_t last_warning_ns_ = 0;
  bool have_baseline_ = false;
  ExecutiveStats baseline_;
};

}  // namespace scooter::rt
