// Time for the executive: a Clock interface with the real CLOCK_MONOTONIC and a virtual
// clock for lockstep simulation and deterministic tests. All times are nanoseconds.
#pragma once

#include <atomic>
#include <cstdint>

namespace scooter::rt {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t now_ns() const = 0;
  // Returns once now_ns() >= deadline_ns (immediately when it already is).
  virtual void sleep_until_ns(int64_t deadline_ns) = 0;
};

// CLOCK_MONOTONIC; sleeps with clock_nanosleep(TIMER_ABSTIME), so a late wake-up never
// shifts later deadlines, and an interrupting signal (EINTR) simply resumes the sleep.
class MonotonicClock final : public Clock {
 public:
  int64_t now_ns() const override;
  void sleep_until_ns(int64_t deadline_ns) override;
};

// Simulated time. Sleeping jumps the time forward to the deadline at once; otherwise
// time moves only when the simulation calls advance()/set(). Deterministic: the same
// calls give the same times. A lockstep simulator may also drive it itself, setting the
// time to Executive::next_release_ns() before each Executive::run_once().
// now_ns() may be read from another thread; only one thread moves the time.
class VirtualClock final : public Clock {
 public:
  explicit VirtualClock(int64_t start_ns = 0) : now_ns_(start_ns) {}

  int64_t now_ns() const override { return now_ns_.load(std::memory_order_acquire); }
  void sleep_until_ns(int64_t deadline_ns) override;

  void advance(int64_t delta_ns);
  // Sets the time; it never goes backwards (an earlier time is ignored).
  void set(int64_t time_ns);

 private:
  std::atomic<int64_t> now_ns_;
};

}  // namespace scooter::rt
