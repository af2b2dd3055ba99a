// The executive on the virtual clock: deterministic checks of the period, overrun
// skipping and counting, stage budgets, late cycles (non-critical skipped, critical run),
// Deadline handles, the stop flag, published statistics and bad registrations.
#include "rt/executive.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include "rt/clock.hpp"

namespace scooter::rt {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kStart = 5 * kMs;

ExecutiveOptions options_ms(int64_t period_ms, int64_t cycle_budget_ms = 0) {
  ExecutiveOptions options;
  options.period_ns = period_ms * kMs;
  options.cycle_budget_ns = cycle_budget_ms * kMs;
  options.stats_publish_interval_ns = 0;
  return options;
}

template <typename Fn>
std::string error_of(Fn&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(Executive, WakesAtEveryReleaseTimeOfThePeriod) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(10));
  std::vector<int64_t> wakes;
  executive.add_stage({"sense", 1 * kMs},
                      [&](const Deadline&) { wakes.push_back(clock.now_ns()); });
  for (int i = 0; i < 5; ++i) executive.run_once();
  ASSERT_EQ(wakes.size(), 5u);
  for (size_t i = 0; i < wakes.size(); ++i) {
    EXPECT_EQ(wakes[i], kStart + static_cast<int64_t>(i) * 10 * kMs) << "cycle " << i;
  }
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.cycles, 5u);
  EXPECT_EQ(stats.deadline_misses, 0u);
  EXPECT_EQ(stats.skipped_periods, 0u);
  EXPECT_EQ(stats.wake_latency.max_ns, 0);
  EXPECT_EQ(stats.period.min_ns, 10 * kMs);
  EXPECT_EQ(stats.period.max_ns, 10 * kMs);
  EXPECT_EQ(executive.next_release_ns(), kStart + 50 * kMs);
}

TEST(Executive, AfterAnOverrunSkipsTheMissedPeriodsWithoutCatchingUp) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(10));
  std::vector<int64_t> wakes;
  int cycle = 0;
  executive.add_stage({"work", 5 * kMs}, [&](const Deadline&) {
    wakes.push_back(clock.now_ns());
    if (cycle++ == 2) clock.advance(35 * kMs);  // released at 20 ms, ends at 55 ms
  });
  for (int i = 0; i < 5; ++i) executive.run_once();
  // Release times 30, 40 and 50 ms had passed: dropped; the next cycle runs at 60 ms.
  const std::vector<int64_t> expected = {0, 10, 20, 60, 70};
  ASSERT_EQ(wakes.size(), expected.size());
  for (size_t i = 0; i < wakes.size(); ++i) EXPECT_EQ(wakes[i], kStart + expected[i] * kMs);
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.deadline_misses, 1u);
  EXPECT_EQ(stats.skipped_periods, 3u);
  EXPECT_EQ(stats.consecutive_deadline_misses, 0u);  // healthy again after the overrun
  EXPECT_EQ(stats.wake_latency.max_ns, 0);           // no cycle ran late: they were skipped instead
}

TEST(Executive, ReportsWhatEachCycleDid) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(10));
  int cycle = 0;
  executive.add_stage({"work", 5 * kMs}, [&](const Deadline&) {
    if (cycle++ == 1) clock.advance(25 * kMs);
  });
  executive.run_once();
  EXPECT_FALSE(executive.last_cycle().deadline_missed);
  const CycleInfo& info = executive.run_once();
  EXPECT_TRUE(info.deadline_missed);
  EXPECT_EQ(info.index, 1u);
  EXPECT_EQ(info.release_ns, kStart + 10 * kMs);
  EXPECT_EQ(info.end_ns, kStart + 35 * kMs);
  EXPECT_EQ(info.periods_skipped, 2u);  // 20 and 30 ms
  EXPECT_EQ(executive.consecutive_deadline_misses(), 1u);
  EXPECT_EQ(executive.next_release_ns(), kStart + 40 * kMs);
}

TEST(Executive, EndingExactlyAtTheNextReleaseIsNotAMiss) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(10));
  executive.add_stage({"work", 20 * kMs}, [&](const Deadline&) { clock.advance(10 * kMs); });
  for (int i = 0; i < 3; ++i) executive.run_once();
  EXPECT_EQ(executive.stats().deadline_misses, 0u);
  EXPECT_EQ(executive.next_release_ns(), kStart + 30 * kMs);
}

TEST(Executive, CountsStageRunsAndOverrunsAgainstTheBudget) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(20));
  int cycle = 0;
  executive.add_stage({"stereo", 2 * kMs}, [&](const Deadline&) {
    clock.advance((cycle++ % 4 == 3 ? 3 : 1) * kMs);  // every fourth run takes 3 ms
  });
  executive.add_stage({"control", kMs / 2}, [&](const Deadline&) { clock.advance(kMs / 10); });
  for (int i = 0; i < 40; ++i) executive.run_once();
  const ExecutiveStats stats = executive.stats();
  const StageStats* stereo = stats.find("stereo");
  ASSERT_NE(stereo, nullptr);
  EXPECT_EQ(stereo->budget_ns, 2 * kMs);
  EXPECT_EQ(stereo->runs, 40u);
  EXPECT_EQ(stereo->overruns, 10u);
  EXPECT_EQ(stereo->skips, 0u);
  // Percentiles are interpolated within a bucket: 1/16 resolution.
  EXPECT_NEAR(static_cast<double>(stereo->duration.p50_ns), 1.0 * kMs, 1.0 * kMs / 16);
  EXPECT_EQ(stereo->duration.max_ns, 3 * kMs);
  EXPECT_NEAR(static_cast<double>(stereo->duration.p99_ns), 3.0 * kMs, 3.0 * kMs / 16);
  const StageStats* control = stats.find("control");
  ASSERT_NE(control, nullptr);
  EXPECT_EQ(control->overruns, 0u);
  EXPECT_EQ(control->duration.max_ns, kMs / 10);
  EXPECT_EQ(stats.cycle_duration.max_ns, 3 * kMs + kMs / 10);
  EXPECT_EQ(stats.find("nothing"), nullptr);
}

TEST(Executive, LateCycleSkipsNonCriticalStagesButRunsCriticalOnes) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(50, 40));
  int cycle = 0;
  int localize_runs = 0;
  int actuate_runs = 0;
  executive.add_stage({"stereo", 15 * kMs}, [&](const Deadline&) {
    if (cycle++ == 1) clock.advance(42 * kMs);  // past the 40 ms cycle budget
  });
  executive.add_stage({"localize", 5 * kMs}, [&](const Deadline&) { ++localize_runs; });
  executive.add_stage({"actuate", 1 * kMs, true}, [&](const Deadline&) { ++actuate_runs; });
  for (int i = 0; i < 4; ++i) executive.run_once();
  EXPECT_EQ(localize_runs, 3);
  EXPECT_EQ(actuate_runs, 4);
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.find("localize")->skips, 1u);
  EXPECT_EQ(stats.find("actuate")->skips, 0u);
  EXPECT_EQ(stats.find("actuate")->runs, 4u);
  EXPECT_EQ(stats.late_cycles, 1u);
  EXPECT_EQ(stats.deadline_misses, 0u);  // 42 ms still ends inside the 50 ms period
}

TEST(Executive, LateWakeUpSkipsNonCriticalStagesAndIsMeasured) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(50, 40));
  int map_runs = 0;
  int actuate_runs = 0;
  executive.add_stage({"map", 5 * kMs}, [&](const Deadline&) { ++map_runs; });
  executive.add_stage({"actuate", 1 * kMs, true}, [&](const Deadline&) { ++actuate_runs; });
  executive.run_once();
  clock.set(executive.next_release_ns() + 45 * kMs);  // the thread got the CPU 45 ms late
  executive.run_once();
  EXPECT_EQ(map_runs, 1);
  EXPECT_EQ(actuate_runs, 2);
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.wake_latency.max_ns, 45 * kMs);
  EXPECT_EQ(stats.find("map")->skips, 1u);
}

TEST(Executive, AnytimeStageStopsAtItsDeadline) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(20));
  int iterations = 0;
  int64_t remaining_at_start = -1;
  executive.add_stage({"gaze", 3 * kMs}, [&](const Deadline& deadline) {
    remaining_at_start = deadline.remaining_ns();
    while (!deadline.expired()) {
      clock.advance(kMs / 4);  // one candidate evaluated
      ++iterations;
    }
    EXPECT_EQ(deadline.remaining_ns(), 0);
  });
  executive.run_once();
  EXPECT_EQ(remaining_at_start, 3 * kMs);
  EXPECT_EQ(iterations, 12);
  EXPECT_EQ(executive.stats().find("gaze")->overruns, 0u);
}

TEST(Executive, NonCriticalDeadlineIsCutToTheCycleBudgetCriticalIsNot) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(50, 40));
  int64_t gaze_deadline = 0;
  int64_t actuate_deadline = 0;
  int64_t actuate_start = 0;
  executive.add_stage({"stereo", 15 * kMs}, [&](const Deadline&) { clock.advance(38 * kMs); });
  executive.add_stage({"gaze", 3 * kMs}, [&](const Deadline& d) { gaze_deadline = d.at_ns(); });
  executive.add_stage({"actuate", 1 * kMs, true}, [&](const Deadline& d) {
    actuate_start = clock.now_ns();
    actuate_deadline = d.at_ns();
  });
  executive.run_once();
  EXPECT_EQ(gaze_deadline, kStart + 40 * kMs);  // 38 + 3 would pass the 40 ms budget
  EXPECT_EQ(actuate_deadline, actuate_start + 1 * kMs);
}

TEST(Executive, RunEndsOnTheStopFlagWithoutAnotherCycle) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(10));
  std::atomic<bool> stop{false};
  int runs = 0;
  executive.add_stage({"sense", kMs}, [&](const Deadline&) {
    if (++runs == 4) stop.store(true);
  });
  EXPECT_EQ(executive.run(stop), 4u);
  EXPECT_EQ(runs, 4);
  EXPECT_EQ(executive.stats().cycles, 4u);
}

TEST(Executive, PublishesStatisticsForAnotherReader) {
  VirtualClock clock(kStart);
  ExecutiveOptions options = options_ms(10);
  options.stats_publish_interval_ns = 30 * kMs;
  Executive executive(clock, options);
  executive.add_stage({"sense", kMs}, [&](const Deadline&) { clock.advance(kMs / 2); });
  ExecutiveStats seen;
  executive.start();
  ASSERT_TRUE(executive.read_published_stats(seen));  // the empty snapshot at start
  EXPECT_EQ(seen.cycles, 0u);
  EXPECT_FALSE(executive.read_published_stats(seen));
  executive.run_once();  // t = 0: published
  ASSERT_TRUE(executive.read_published_stats(seen));
  EXPECT_EQ(seen.cycles, 1u);
  executive.run_once();  // 10 ms
  executive.run_once();  // 20 ms
  EXPECT_FALSE(executive.read_published_stats(seen));
  executive.run_once();  // 30 ms: due again
  ASSERT_TRUE(executive.read_published_stats(seen));
  EXPECT_EQ(seen.cycles, 4u);
  EXPECT_EQ(seen.stage_count, 1u);
  EXPECT_EQ(seen.stages[0].name(), "sense");
  EXPECT_EQ(seen.stages[0].duration.max_ns, kMs / 2);
  EXPECT_EQ(seen.period_ns, 10 * kMs);
}

TEST(Executive, StageTimerMeasuresWhileTheLoopClockSchedules) {
  VirtualClock clock(kStart);
  VirtualClock cpu_time;
  ExecutiveOptions options = options_ms(10);
  options.stage_timer = &cpu_time;
  Executive executive(clock, options);
  executive.add_stage({"stereo", 2 * kMs}, [&](const Deadline&) { cpu_time.advance(7 * kMs); });
  executive.run_once();
  executive.run_once();
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.find("stereo")->duration.max_ns, 7 * kMs);
  EXPECT_EQ(stats.find("stereo")->overruns, 2u);
  EXPECT_EQ(stats.deadline_misses, 0u);  // the loop's time did not move
}

TEST(Executive, ResetStatsStartsAfresh) {
  VirtualClock clock(kStart);
  Executive executive(clock, options_ms(10));
  executive.add_stage({"sense", kMs}, [&](const Deadline&) { clock.advance(2 * kMs); });
  for (int i = 0; i < 3; ++i) executive.run_once();
  executive.reset_stats();
  executive.run_once();
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.cycles, 1u);
  EXPECT_EQ(stats.find("sense")->runs, 1u);
  EXPECT_EQ(stats.find("sense")->overruns, 1u);
}

TEST(Executive, RejectsBadOptionsAndRegistrationsNamingWhatWasExpected) {
  VirtualClock clock;
  EXPECT_NE(error_of([&] { Executive e(clock, options_ms(0)); }).find("period_ns must be > 0"),
            std::string::npos);
  EXPECT_NE(error_of([&] { Executive e(clock, options_ms(10, 20)); }).find("cycle_budget_ns"),
            std::string::npos);

  Executive executive(clock, options_ms(10));
  auto noop = [](const Deadline&) {};
  executive.add_stage({"sense", kMs}, noop);
  const std::string duplicate = error_of([&] { executive.add_stage({"sense", kMs}, noop); });
  EXPECT_NE(duplicate.find("stage 'sense'"), std::string::npos) << duplicate;
  EXPECT_NE(duplicate.find("in use"), std::string::npos) << duplicate;
  const std::string budget = error_of([&] { executive.add_stage({"map", 0}, noop); });
  EXPECT_NE(budget.find("stage 'map': budget_ns must be > 0, got 0"), std::string::npos) << budget;
  EXPECT_NE(error_of([&] {
              executive.add_stage({"", kMs}, noop);
            }).find("name must be"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              executive.add_stage({std::string(40, 'x'), kMs}, noop);
            }).find("1..31 characters"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              executive.add_stage({"nofn", kMs}, StageFunction{});
            }).find("no function"),
            std::string::npos);
  for (size_t i = executive.stage_count(); i < kMaxStages; ++i) {
    executive.add_stage({"s" + std::to_string(i), kMs}, noop);
  }
  EXPECT_NE(error_of([&] {
              executive.add_stage({"one_more", kMs}, noop);
            }).find("at most 16"),
            std::string::npos);

  Executive started(clock, options_ms(10));
  started.start();
  EXPECT_NE(error_of([&] {
              started.add_stage({"late", kMs}, noop);
            }).find("before start"),
            std::string::npos);
}

}  // namespace
}  // namespace scooter::rt
