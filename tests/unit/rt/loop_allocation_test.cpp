// "After warm-up the loop does no heap allocation" (DESIGN.md section 3), checked: cycles
// of the executive with its stages, statistics, the watchdog pinger and the hand-over
// buffers run under the allocation guard. Every stage that joins the loop is added here.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>

#include "rt/clock.hpp"
#include "rt/executive.hpp"
#include "rt/log.hpp"
#include "rt/sd_notify.hpp"
#include "rt/spsc_queue.hpp"
#include "rt/triple_buffer.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/rt/notify_socket.hpp"

namespace scooter::rt {
namespace {

using scooter::test::AllocationScope;
using scooter::test::ExpectNoAllocations;

constexpr int64_t kMs = 1'000'000;

struct Pose {
  double x = 0, y = 0, theta = 0;
};

// The loop of the daemon skeleton with stand-in work in each stage: what matters here
// is what the executive and the rt/ helpers do around the stages.
class LoopFixture {
 public:
  LoopFixture(Clock& clock, ExecutiveOptions options)
      : clock_(clock), executive_(clock, options), pinger_(notifier_), commands_(64) {
    executive_.add_stage({"sense", 1 * kMs}, [this](const Deadline&) {
      for (size_t i = 0; i < odometry_.size(); ++i) odometry_[i] = std::sin(double(cycle_ + i));
    });
    executive_.add_stage({"predict", kMs / 5}, [this](const Deadline&) {
      pose_.x += 0.01 * std::cos(pose_.theta);
      pose_.theta += 0.001 * odometry_[0];
    });
    executive_.add_stage({"gaze", 3 * kMs}, [this](const Deadline& deadline) {
      // Anytime: evaluate candidates until the deadline (or all are done).
      for (int candidate = 0; candidate < 64 && !deadline.expired(); ++candidate) {
        best_ = std::max(best_, std::cos(0.1 * candidate + pose_.theta));
      }
    });
    executive_.add_stage({"actuate", kMs / 2, true}, [this](const Deadline&) {
      commands_.try_push(pose_);
      pose_out_.write(pose_);
      pinger_.on_cycle(clock_.now_ns(), executive_.consecutive_deadline_misses() < 3);
      if (executive_.last_cycle().deadline_missed && overrun_log_.allow(clock_.now_ns())) {
        ++overrun_warnings_;  // the app would hand this to a logging thread
      }
      if (++cycle_ == stop_at_cycle_ && stop_ != nullptr) stop_->store(true);
    });
  }

  // The actuate stage sets `stop` once the loop has run `cycles` cycles in all.
  void stop_after(uint64_t cycles, std::atomic<bool>& stop) {
    stop_at_cycle_ = cycles;
    stop_ = &stop;
  }
  uint64_t cycles() const { return cycle_; }

  Executive& executive() { return executive_; }
  WatchdogPinger& pinger() { return pinger_; }
  void drain() {
    Pose p;
    while (commands_.try_pop(p)) {
    }
    pose_out_.update();
  }

 private:
  Clock& clock_;
  Executive executive_;
  SystemdNotifier notifier_;
  WatchdogPinger pinger_;
  SpscQueue<Pose> commands_;
  TripleBuffer<Pose> pose_out_;
  RateLimiter overrun_log_;
  std::array<double, 32> odometry_{};
  Pose pose_;
  double best_ = -1;
  uint64_t cycle_ = 0;
  uint64_t stop_at_cycle_ = 0;
  std::atomic<bool>* stop_ = nullptr;
  int overrun_warnings_ = 0;
};

TEST(LoopAllocation, CyclesOnTheVirtualClockAllocateNothingAfterWarmUp) {
  // Watchdog 20 ms: the pinger pings every 10 ms; a thread drains the socket like systemd.
  testing::NotifySocket socket(20'000, testing::NotifySocket::Mode::kBackgroundReader);
  VirtualClock clock;
  ExecutiveOptions options;
  options.period_ns = 5 * kMs;
  options.stats_publish_interval_ns = 0;  // publish the statistics every cycle
  LoopFixture loop(clock, options);
  for (int i = 0; i < 10; ++i) loop.executive().run_once();  // warm-up
  loop.drain();
  {
    ExpectNoAllocations guard("500 cycles of the loop");
    for (int i = 0; i < 500; ++i) {
      if (i % 100 == 50) clock.advance(12 * kMs);  // an overrun: skipping and counting paths
      loop.executive().run_once();
      if (i % 32 == 0) loop.drain();
    }
  }
  EXPECT_GT(loop.pinger().pings(), 100u);  // the pinger was really sending
  // Sent, or refused at once when the reader lagged behind the fast virtual time.
  EXPECT_FALSE(socket.drain().empty());
  EXPECT_EQ(loop.executive().stats().deadline_misses, 5u);
}

TEST(LoopAllocation, RunOnTheRealClockAllocatesNothingAfterWarmUp) {
  testing::NotifySocket socket(4'000, testing::NotifySocket::Mode::kBackgroundReader);
  MonotonicClock clock;
  ExecutiveOptions options;
  options.period_ns = 1 * kMs;
  options.stats_publish_interval_ns = 0;
  LoopFixture loop(clock, options);
  std::atomic<bool> stop{false};
  loop.stop_after(310, stop);
  for (int i = 0; i < 10; ++i) loop.executive().run_once();  // warm-up
  AllocationScope scope;
  loop.executive().run(stop);  // until the actuate stage sets the flag: the stop path too
  EXPECT_EQ(scope.count(), 0u) << scope.bytes() << " bytes";
  EXPECT_EQ(loop.cycles(), 310u);
  EXPECT_GT(loop.pinger().pings(), 0u);
  EXPECT_FALSE(socket.drain().empty());
}

}  // namespace
}  // namespace scooter::rt
