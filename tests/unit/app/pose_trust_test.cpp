// Where the daemon's pose came from and what follows from it (issue 10 item 7): when it
// relocalizes by itself, when driving waits for a pose, and the trust decision on a
// relocalization's covariance.
#include "app/pose_trust.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>
#include <string>

namespace scooter::app {
namespace {

using State = Relocalization::State;
using ::testing::HasSubstr;

StartRelocalizeInput fresh_daemon_with_visual_map() {
  StartRelocalizeInput in;
  in.enabled = true;
  in.mode = Mode::kIdle;
  in.pose = PoseSource::kUnknown;
  in.map_with_visual_map = true;
  in.attempted = false;
  in.relocalization = State::kNone;
  return in;
}

TEST(PoseTrust, AFreshDaemonWithAVisualMapAndNoPoseRelocalizesByItself) {
  EXPECT_TRUE(should_relocalize_at_start(fresh_daemon_with_visual_map()));
}

TEST(PoseTrust, ATrustedPoseFromAnySourceNeedsNoRelocalization) {
  for (const PoseSource source :
       {PoseSource::kTaught, PoseSource::kGiven, PoseSource::kRelocalized}) {
    StartRelocalizeInput in = fresh_daemon_with_visual_map();
    in.pose = source;
    EXPECT_FALSE(should_relocalize_at_start(in)) << to_string(source);
    EXPECT_TRUE(is_trusted(source));
  }
  EXPECT_FALSE(is_trusted(PoseSource::kUnknown));
}

TEST(PoseTrust, NoStartRelocalizationWithoutAVisualMapOutsideIdleTwiceOrWhenOff) {
  StartRelocalizeInput in = fresh_daemon_with_visual_map();
  in.map_with_visual_map = false;
  EXPECT_FALSE(should_relocalize_at_start(in));
  for (const Mode mode : {Mode::kBoot, Mode::kTeach, Mode::kRepeat, Mode::kFault, Mode::kEstop}) {
    in = fresh_daemon_with_visual_map();
    in.mode = mode;
    EXPECT_FALSE(should_relocalize_at_start(in)) << to_string(mode);
  }
  in = fresh_daemon_with_visual_map();
  in.attempted = true;  // an uncertain answer waits for the operator: not again by itself
  EXPECT_FALSE(should_relocalize_at_start(in));
  in = fresh_daemon_with_visual_map();
  in.enabled = false;
  EXPECT_FALSE(should_relocalize_at_start(in));
  for (const State busy : {State::kSweeping, State::kEstimating}) {
    in = fresh_daemon_with_visual_map();
    in.relocalization = busy;
    EXPECT_FALSE(should_relocalize_at_start(in)) << to_string(busy);
  }
  // A relocalization asked for before (uncertain, failed, cancelled) is no reason not to try
  // on a newly loaded map.
  for (const State done : {State::kUncertain, State::kFailed, State::kCancelled}) {
    in = fresh_daemon_with_visual_map();
    in.relocalization = done;
    EXPECT_TRUE(should_relocalize_at_start(in)) << to_string(done);
  }
}

TEST(PoseTrust, DrivingOnAVisualMapWaitsForATrustedPoseAndSaysWhatToDo) {
  // No refusal (an empty reason) once the pose is given, relocalized or taught, whatever the
  // last relocalization said.
  EXPECT_TRUE(pose_refusal(PoseSource::kGiven, true, State::kNone).empty());
  EXPECT_TRUE(pose_refusal(PoseSource::kRelocalized, true, State::kTrusted).empty());
  EXPECT_TRUE(pose_refusal(PoseSource::kTaught, true, State::kUncertain).empty());
  // Without a visual map: teach and repeat's assumption (the scooter starts at the teach start).
  EXPECT_TRUE(pose_refusal(PoseSource::kUnknown, false, State::kNone).empty());
  const std::string sweeping(pose_refusal(PoseSource::kUnknown, true, State::kSweeping));
  EXPECT_THAT(sweeping, HasSubstr("relocalizing"));
  EXPECT_THAT(sweeping, HasSubstr("wait"));
  const std::string uncertain(pose_refusal(PoseSource::kUnknown, true, State::kUncertain));
  EXPECT_THAT(uncertain, HasSubstr("relocalization uncertain: ask the operator"));
  EXPECT_THAT(uncertain, HasSubstr("pose X Y HEADING_DEG"));
  EXPECT_THAT(std::string(pose_refusal(PoseSource::kUnknown, true, State::kFailed)),
              HasSubstr("relocalization failed"));
  EXPECT_THAT(std::string(pose_refusal(PoseSource::kUnknown, true, State::kNone)),
              HasSubstr("no trusted pose: relocalize"));
  EXPECT_THAT(std::string(pose_refusal(PoseSource::kUnknown, true, State::kCancelled)),
              HasSubstr("no trusted pose"));
}

TEST(PoseTrust, ARelocalizationIsTrustedOnlyWithinTheTrustSigma) {
  EXPECT_EQ(trust_decision(0.1, 0.3), State::kTrusted);
  EXPECT_EQ(trust_decision(0.3, 0.3), State::kTrusted);
  EXPECT_EQ(trust_decision(0.31, 0.3), State::kUncertain);
  EXPECT_EQ(trust_decision(1.1, 0.3), State::kUncertain);  // across a taught line
  EXPECT_EQ(trust_decision(std::numeric_limits<double>::quiet_NaN(), 0.3), State::kUncertain);
  EXPECT_EQ(trust_decision(std::numeric_limits<double>::infinity(), 0.3), State::kUncertain);
}

TEST(PoseTrust, SourcesHaveNames) {
  EXPECT_EQ(to_string(PoseSource::kUnknown), "unknown");
  EXPECT_EQ(to_string(PoseSource::kTaught), "taught");
  EXPECT_EQ(to_string(PoseSource::kGiven), "given");
  EXPECT_EQ(to_string(PoseSource::kRelocalized), "relocalized");
}

}  // namespace
}  // namespace scooter::app
