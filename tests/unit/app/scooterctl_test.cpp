// scooterctl's pure parts: the teleop keys and set point, and the text made from replies.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "app/scooterctl_client.hpp"
#include "app/scooterctl_teleop.hpp"

namespace scooter::app {
namespace {

using nlohmann::json;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Not;
using K = TeleopKey;

TEST(TeleopKeys, ArrowsLettersAndQuitKeysAreDecoded) {
  std::string pending;
  EXPECT_THAT(decode_keys("\x1b[A\x1b[B\x1b[C\x1b[D", pending),
              ElementsAre(K::kFaster, K::kSlower, K::kRight, K::kLeft));
  EXPECT_THAT(decode_keys("\x1bOA", pending), ElementsAre(K::kFaster));  // application mode
  EXPECT_THAT(decode_keys("wasd c", pending),
              ElementsAre(K::kFaster, K::kLeft, K::kSlower, K::kRight, K::kHalt, K::kCenter));
  EXPECT_THAT(decode_keys("q", pending), ElementsAre(K::kQuit));
  EXPECT_THAT(decode_keys("\x03", pending), ElementsAre(K::kQuit));  // Ctrl-C in raw mode
  EXPECT_THAT(decode_keys("\x1b", pending), ElementsAre(K::kQuit));  // ESC alone
  EXPECT_THAT(decode_keys("xyz\x1b[5~", pending), ElementsAre());    // others ignored
  EXPECT_TRUE(pending.empty());
}

TEST(TeleopKeys, AnEscapeSequenceSplitAcrossReadsIsJoined) {
  std::string pending;
  EXPECT_THAT(decode_keys("w\x1b[", pending), ElementsAre(K::kFaster));
  EXPECT_EQ(pending, "\x1b[");
  EXPECT_THAT(decode_keys("A", pending), ElementsAre(K::kFaster));
  EXPECT_TRUE(pending.empty());
}

TEST(TeleopSetpoint, StepsAreClampedToTheLimits) {
  TeleopSteps steps;
  steps.speed_step_m_s = 0.1;
  steps.max_speed_m_s = 0.25;
  steps.steering_step_deg = 10.0;
  steps.max_steering_deg = 15.0;
  TeleopSetpoint p;
  p = apply_key(p, K::kFaster, steps);
  p = apply_key(p, K::kFaster, steps);
  EXPECT_DOUBLE_EQ(p.speed_m_s, 0.2);
  p = apply_key(p, K::kFaster, steps);
  EXPECT_DOUBLE_EQ(p.speed_m_s, 0.25);
  p = apply_key(p, K::kLeft, steps);
  p = apply_key(p, K::kLeft, steps);
  EXPECT_DOUBLE_EQ(p.steering_deg, 15.0);  // + = left
  p = apply_key(p, K::kRight, steps);
  EXPECT_DOUBLE_EQ(p.steering_deg, 5.0);
  p = apply_key(p, K::kHalt, steps);
  EXPECT_DOUBLE_EQ(p.speed_m_s, 0.0);
  EXPECT_DOUBLE_EQ(p.steering_deg, 5.0);
  p = apply_key(p, K::kCenter, steps);
  EXPECT_DOUBLE_EQ(p.steering_deg, 0.0);
  for (int i = 0; i < 10; ++i) p = apply_key(p, K::kSlower, steps);
  EXPECT_DOUBLE_EQ(p.speed_m_s, -0.25);
}

TEST(ScooterctlText, StatusShowsModeCauseHealthAndOdometry) {
  const json s = {{"mode", "FAULT"},
                  {"action", "brake-and-latch"},
                  {"cause", "odometry stale"},
                  {"health", {"odometry stale"}},
                  {"cycles", 40},
                  {"deadline_misses", 0},
                  {"odometry_age_ms", nullptr},
                  {"travel_m", 1.234},
                  {"manual", false},
                  {"can_state", "ok"},
                  {"status_age_ms", 12.0}};
  const std::string text = format_status(s);
  EXPECT_THAT(text, HasSubstr("mode       FAULT (brake-and-latch: odometry stale)"));
  EXPECT_THAT(text, HasSubstr("health     odometry stale"));
  EXPECT_THAT(text, HasSubstr("odometry   none received"));
  EXPECT_THAT(text, HasSubstr("travel     1.23 m"));
  const std::string fine = format_status(
      {{"mode", "IDLE"}, {"cause", nullptr}, {"health", json::array()}, {"odometry_age_ms", 4.0}});
  EXPECT_THAT(fine, HasSubstr("mode       IDLE\n"));
  EXPECT_THAT(fine, HasSubstr("health     ok"));
  EXPECT_THAT(fine, HasSubstr("odometry   4 ms old"));
}

TEST(ScooterctlText, StatusShowsTheExplorationUnderWayAndWhyTheLastOneEnded) {
  const json running = {{"mode", "EXPLORE"},
                        {"explore",
                         {{"active", true},
                          {"policy", "star"},
                          {"images", 3},
                          {"max_images", 8},
                          {"steps", 5},
                          {"max_steps", 3000},
                          {"count", 0}}}};
  EXPECT_THAT(format_status(running),
              HasSubstr("explore    star under way: 3 of 8 images, 5 of 3000 steps\n"));
  const json ended = {{"mode", "IDLE"},
                      {"explore",
                       {{"active", false},
                        {"policy", "concentric"},
                        {"stop", "unsafe"},
                        {"message", "the next action would come too near an obstacle"},
                        {"images", 12},
                        {"steps", 30},
                        {"count", 1}}}};
  EXPECT_THAT(format_status(ended),
              HasSubstr("explore    concentric ended: unsafe (the next action would come too "
                        "near an obstacle), 12 images, 30 steps\n"));
  // Never explored: no line.
  const json never = {{"mode", "IDLE"}, {"explore", {{"active", false}, {"count", 0}}}};
  EXPECT_THAT(format_status(never), Not(HasSubstr("explore")));
}

TEST(ScooterctlText, StatusShowsAMissedGoalAndAnArrival) {
  const json missed = {{"mode", "IDLE"},
                       {"cause", nullptr},
                       {"health", json::array()},
                       {"goal",
                        {{"arrived", false},
                         {"missed", true},
                         {"miss_m", 0.153},
                         {"tolerance_m", 0.05},
                         {"fault",
                          "repeat missed the goal: the path ended 0.153 m from it "
                          "(planning.goal_tolerance_m 0.050)"}}}};
  EXPECT_THAT(format_status(missed),
              HasSubstr("repeat     repeat missed the goal: the path ended "
                        "0.153 m from it (planning.goal_tolerance_m 0.050)\n"));
  const json arrived = {{"mode", "IDLE"},
                        {"goal",
                         {{"arrived", true},
                          {"missed", false},
                          {"miss_m", nullptr},
                          {"tolerance_m", 0.05},
                          {"fault", nullptr}}}};
  EXPECT_THAT(format_status(arrived), HasSubstr("repeat     arrived at the goal\n"));
  // No repeat yet (or a daemon without the field): no line.
  EXPECT_THAT(format_status({{"mode", "IDLE"}}), Not(HasSubstr("repeat ")));
}

TEST(ScooterctlText, StatsShowsEveryStageAndTheCounters) {
  const json st = {{"period_ms", 50.0},
                   {"cycles", 100},
                   {"deadline_misses", 2},
                   {"stages",
                    {{{"name", "sense"},
                      {"budget_ms", 1.0},
                      {"p50_ms", 0.1},
                      {"p99_ms", 0.4},
                      {"max_ms", 1.5},
                      {"overruns", 3},
                      {"skips", 0}}}},
                   {"can", {{"state", "ok"}, {"rx_frames", 900}, {"odometry", {{"bad_crc", 4}}}}},
                   {"camera", nullptr},
                   {"process", {{"peak_rss_mb", 12.5}}}};
  const std::string text = format_stats(st);
  EXPECT_THAT(text, HasSubstr("sense          1.000     0.100     0.400     1.500         3"));
  EXPECT_THAT(text, HasSubstr("deadline misses 2"));
  EXPECT_THAT(text, HasSubstr("rx 900"));
  EXPECT_THAT(text, HasSubstr("bad CRC 4"));
  EXPECT_THAT(text, HasSubstr("camera     none in this build"));
  EXPECT_THAT(text, HasSubstr("peak RSS 12.5 MB"));
}

TEST(ControlClient, AMissingSocketIsUnreachableWithThePath) {
  try {
    ControlClient client("/nonexistent-dir/control.sock");
    FAIL() << "connecting must fail";
  } catch (const Unreachable& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot reach scooterd at /nonexistent-dir/control.sock"));
    EXPECT_THAT(e.what(), HasSubstr("No such file or directory"));
  }
}

}  // namespace
}  // namespace scooter::app
