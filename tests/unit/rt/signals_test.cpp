// Signals become flags: SIGTERM and SIGINT request a stop, SIGHUP a reload; the
// executive, polling the stop flag, ends before running another cycle.
#include "rt/signals.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include "rt/clock.hpp"
#include "rt/executive.hpp"

namespace scooter::rt {
namespace {

void clear_flags() {
  signal_flags().stop.store(false);
  signal_flags().reload.store(false);
  signal_flags().last_signal.store(0);
}

TEST(Signals, TermAndIntRequestAStop) {
  SignalFlags& flags = install_signal_handlers();
  EXPECT_EQ(&flags, &signal_flags());
  for (int signal_number : {SIGTERM, SIGINT}) {
    clear_flags();
    ASSERT_EQ(raise(signal_number), 0);
    EXPECT_TRUE(flags.stop.load()) << signal_number;
    EXPECT_FALSE(flags.reload.load()) << signal_number;
    EXPECT_EQ(flags.last_signal.load(), signal_number);
  }
  clear_flags();
}

TEST(Signals, HupRequestsAReloadOnce) {
  install_signal_handlers();
  clear_flags();
  ASSERT_EQ(raise(SIGHUP), 0);
  ASSERT_EQ(raise(SIGHUP), 0);
  EXPECT_FALSE(signal_flags().stop.load());
  EXPECT_TRUE(take_reload_request());
  EXPECT_FALSE(take_reload_request());
  clear_flags();
}

TEST(Signals, SigtermEndsTheLoopBeforeTheNextCycle) {
  install_signal_handlers();
  clear_flags();
  VirtualClock clock;
  ExecutiveOptions options;
  options.period_ns = 10'000'000;
  Executive executive(clock, options);
  int runs = 0;
  executive.add_stage({"sense", 1'000'000}, [&](const Deadline&) {
    if (++runs == 3) raise(SIGTERM);
  });
  EXPECT_EQ(executive.run(signal_flags().stop), 3u);
  EXPECT_EQ(runs, 3);
  clear_flags();
}

}  // namespace
}  // namespace scooter::rt
