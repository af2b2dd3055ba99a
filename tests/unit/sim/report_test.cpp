// The run report's process section (issue 8 item 8): the peak RSS of the run with real stage
// timing, null with the virtual clock so that the default report stays byte-identical.
#include "sim/scooter_sim/report.hpp"

#include <gtest/gtest.h>

namespace scooter::sim {
namespace {

TEST(RunReport, GivesThePeakRssWithRealTimingAndNullWithTheVirtualClock) {
  const World world;
  const LockstepResult result;
  LockstepOptions options;
  options.real_stage_timing = false;
  const auto virtual_report = make_report(world, options, result);
  ASSERT_TRUE(virtual_report.contains("process"));
  EXPECT_TRUE(virtual_report["process"]["peak_rss_mb"].is_null());
  EXPECT_EQ(virtual_report.dump(), make_report(world, options, result).dump());

  options.real_stage_timing = true;
  const auto real_report = make_report(world, options, result);
  ASSERT_TRUE(real_report["process"]["peak_rss_mb"].is_number());
  // This test process: more than its code, less than a runaway.
  EXPECT_GT(real_report["process"]["peak_rss_mb"].get<double>(), 1.0);
  EXPECT_LT(real_report["process"]["peak_rss_mb"].get<double>(), 4096.0);
}

}  // namespace
}  // namespace scooter::sim
