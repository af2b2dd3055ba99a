// The Deadline handle a stage receives each cycle: an absolute time on the loop's clock,
// so an anytime stage (search, matching, gaze candidates) can stop in time and keep its
// best answer so far.
#pragma once

#include <algorithm>
#include <cstdint>

#include "rt/clock.hpp"

namespace scooter::rt {

class Deadline {
 public:
  Deadline(const Clock& clock, int64_t at_ns) : clock_(&clock), at_ns_(at_ns) {}

  int64_t at_ns() const { return at_ns_; }
  bool expired() const { return clock_->now_ns() >= at_ns_; }
  // Time left, 0 once expired.
  int64_t remaining_ns() const { return std::max<int64_t>(0, at_ns_ - clock_->now_ns()); }

 private:
  const Clock* clock_;
  int64_t at_ns_;
};

}  // namespace scooter::rt
