// The real and the virtual clock (see clock.hpp).
#include "rt/clock.hpp"

#include <cerrno>
#include <ctime>

namespace scooter::rt {

namespace {
constexpr int64_t kNsPerSecond = 1'000'000'000;
}

int64_t MonotonicClock::now_ns() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * kNsPerSecond + ts.tv_nsec;
}

void MonotonicClock::sleep_until_ns(int64_t deadline_ns) {
  if (deadline_ns <= 0) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerSecond);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerSecond);
  // clock_nanosleep returns the error number (not -1/errno). With TIMER_ABSTIME a retry
  // after EINTR sleeps to the same absolute deadline, so nothing drifts.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void VirtualClock::sleep_until_ns(int64_t deadline_ns) {
  set(deadline_ns);
}

void VirtualClock::advance(int64_t delta_ns) {
  if (delta_ns > 0) now_ns_.fetch_add(delta_ns, std::memory_order_acq_rel);
}

void VirtualClock::set(int64_t time_ns) {
  int64_t current = now_ns_.load(std::memory_order_relaxed);
  while (time_ns > current &&
         !now_ns_.compare_exchange_weak(current, time_ns, std::memory_order_acq_rel)) {
  }
}

}  // namespace scooter::rt
