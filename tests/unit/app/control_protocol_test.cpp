// The control protocol's parser and replies: every valid request becomes the right command or
// query, and every malformed one an error whose message says what, where and what was expected.
#include "app/control_protocol.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace scooter::app {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::Not;
using Kind = DaemonCommand::Kind;

ParsedRequest parse(std::string_view line) {
  return parse_request(line);
}

// The error text of a request that must be refused as invalid.
std::string invalid(std::string_view line) {
  const ParsedRequest r = parse(line);
  EXPECT_EQ(r.kind, ParsedRequest::Kind::kError) << line;
  EXPECT_EQ(r.error_kind, ErrorKind::kInvalid) << line;
  return r.error;
}

TEST(ControlProtocol, QueriesAreAnsweredByTheServer) {
  const ParsedRequest status = parse(R"({"id":7,"cmd":"status"})");
  ASSERT_EQ(status.kind, ParsedRequest::Kind::kQuery);
  EXPECT_EQ(status.query, Query::kStatus);
  ASSERT_TRUE(status.id.has_value());
  EXPECT_EQ(*status.id, 7u);
  EXPECT_EQ(parse(R"({"cmd":"stats"})").query, Query::kStats);
  EXPECT_EQ(parse(R"({"cmd":"watch"})").query, Query::kWatch);
  EXPECT_FALSE(parse(R"({"cmd":"stats"})").id.has_value());
}

TEST(ControlProtocol, CommandsBecomeDaemonCommands) {
  const ParsedRequest start = parse(R"({"id":1,"cmd":"teach","action":"start"})");
  ASSERT_EQ(start.kind, ParsedRequest::Kind::kCommand);
  EXPECT_EQ(start.command.kind, Kind::kTeachStart);
  EXPECT_EQ(start.name, "teach start");
  EXPECT_EQ(parse(R"({"cmd":"teach","action":"stop"})").command.kind, Kind::kTeachStop);
  EXPECT_EQ(parse(R"({"cmd":"repeat"})").command.kind, Kind::kRepeat);
  EXPECT_EQ(parse(R"({"cmd":"stop"})").command.kind, Kind::kStop);
  EXPECT_EQ(parse(R"({"cmd":"reset"})").command.kind, Kind::kReset);
  EXPECT_EQ(parse(R"({"cmd":"reset"})").kind, ParsedRequest::Kind::kCommand);
}

TEST(ControlProtocol, RelocalizeIsACommandForTheLoopWithNoArguments) {
  const ParsedRequest r = parse(R"({"id":3,"cmd":"relocalize"})");
  ASSERT_EQ(r.kind, ParsedRequest::Kind::kCommand) << r.error;
  EXPECT_EQ(r.command.kind, Kind::kRelocalize);
  EXPECT_EQ(r.name, "relocalize");
  EXPECT_THAT(invalid(R"({"cmd":"relocalize","x":1.0})"),
              HasSubstr("'relocalize' takes no arguments, got 'x'"));
  EXPECT_THAT(invalid(R"({"cmd":"relocalise"})"), HasSubstr("relocalize"));
}

TEST(ControlProtocol, StatusSaysWhenTheLastRepeatMissedItsGoal) {
  DaemonStatus s;
  s.mode = Mode::kIdle;
  s.goal_tolerance_m = 0.05;
  const nlohmann::ordered_json none = status_to_json(s, -1);
  ASSERT_TRUE(none.contains("goal"));
  EXPECT_EQ(none["goal"]["arrived"], false);
  EXPECT_EQ(none["goal"]["missed"], false);
  EXPECT_TRUE(none["goal"]["miss_m"].is_null());
  EXPECT_TRUE(none["goal"]["fault"].is_null());
  EXPECT_THAT(none["line"].get<std::string>(), Not(HasSubstr("missed")));
  s.missed_goal = true;
  s.goal_miss_m = 0.153;
  const nlohmann::ordered_json j = status_to_json(s, -1);
  EXPECT_EQ(j["mode"], "IDLE");
  EXPECT_EQ(j["goal"]["missed"], true);
  EXPECT_DOUBLE_EQ(j["goal"]["miss_m"].get<double>(), 0.153);
  EXPECT_DOUBLE_EQ(j["goal"]["tolerance_m"].get<double>(), 0.05);
  const std::string fault = j["goal"]["fault"].get<std::string>();
  EXPECT_THAT(fault, HasSubstr("repeat missed the goal"));
  EXPECT_THAT(fault, HasSubstr("0.153 m"));
  EXPECT_THAT(fault, HasSubstr("planning.goal_tolerance_m 0.050"));
  EXPECT_THAT(j["line"].get<std::string>(), HasSubstr(fault));
  s.missed_goal = false;
  s.arrived = true;
  EXPECT_EQ(status_to_json(s, -1)["goal"]["arrived"], true);
  EXPECT_TRUE(status_to_json(s, -1)["goal"]["fault"].is_null());
}

TEST(ControlProtocol, PoseGivesTheLoopThePoseAndNeedsAllThreeNumbers) {
  const ParsedRequest r = parse(R"({"id":4,"cmd":"pose","x":3.0,"y":-1.5,"heading_deg":90})");
  ASSERT_EQ(r.kind, ParsedRequest::Kind::kCommand) << r.error;
  EXPECT_EQ(r.command.kind, Kind::kSetPose);
  EXPECT_EQ(r.name, "pose");
  EXPECT_DOUBLE_EQ(r.command.x_m, 3.0);
  EXPECT_DOUBLE_EQ(r.command.y_m, -1.5);
  EXPECT_TRUE(r.command.has_heading);
  EXPECT_NEAR(r.command.heading_rad, std::numbers::pi / 2, 1e-12);
  EXPECT_THAT(invalid(R"({"cmd":"pose","x":3.0,"y":1.0})"),
              HasSubstr("'pose' needs 'heading_deg' (a number, deg)"));
  EXPECT_THAT(invalid(R"({"cmd":"pose","y":1.0,"heading_deg":0})"), HasSubstr("needs 'x'"));
  EXPECT_THAT(invalid(R"({"cmd":"pose","x":"3","y":1.0,"heading_deg":0})"),
              HasSubstr("'x' of 'pose' must be a number (m), got string \"3\""));
  EXPECT_THAT(invalid(R"({"cmd":"pose","x":3,"y":1.0,"heading_deg":400})"),
              HasSubstr("out of range, expected -360 to 360 deg"));
  EXPECT_THAT(invalid(R"({"cmd":"pose","x":3,"y":1.0,"heading_deg":0,"z":1})"), HasSubstr("'z'"));
}

TEST(ControlProtocol, StatusSaysWhereThePoseCameFromAndWhyDrivingWaits) {
  DaemonStatus s;
  s.pose_source = PoseSource::kUnknown;
  s.pose_refusal = pose_refusal(PoseSource::kUnknown, true, Relocalization::State::kUncertain);
  nlohmann::ordered_json j = status_to_json(s, -1);
  EXPECT_EQ(j["pose_source"], "unknown");
  EXPECT_EQ(j["pose_trusted"], false);
  EXPECT_THAT(j["drive_refusal"].get<std::string>(),
              HasSubstr("relocalization uncertain: ask the operator"));
  EXPECT_THAT(j["line"].get<std::string>(), HasSubstr("ask the operator"));
  s.pose_source = PoseSource::kRelocalized;
  s.pose_refusal = {};
  j = status_to_json(s, -1);
  EXPECT_EQ(j["pose_source"], "relocalized");
  EXPECT_EQ(j["pose_trusted"], true);
  EXPECT_TRUE(j["drive_refusal"].is_null());
}

TEST(ControlProtocol, StatusShowsTheLastRelocalization) {
  DaemonStatus s;
  s.relocalization.state = Relocalization::State::kUncertain;
  s.relocalization.pose.mean = Eigen::Vector3d(1.0, 2.0, 0.5);
  s.relocalization.sigma_m = 0.7;
  const nlohmann::ordered_json j = status_to_json(s, -1);
  ASSERT_TRUE(j.contains("relocalization"));
  const auto& r = j["relocalization"];
  EXPECT_EQ(r["state"], "uncertain");
  EXPECT_EQ(r["trusted"], false);
  EXPECT_THAT(r["message"].get<std::string>(), HasSubstr("ask the operator"));
  EXPECT_DOUBLE_EQ(r["x_m"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r["sigma_m"].get<double>(), 0.7);
  s.relocalization = Relocalization{};
  EXPECT_TRUE(status_to_json(s, -1)["relocalization"]["x_m"].is_null());
}

TEST(ControlProtocol, ExploreCarriesThePolicyAndTheLimits) {
  const ParsedRequest r =
      parse(R"({"id":4,"cmd":"explore","policy":"figureeight","max_images":8,"max_steps":40})");
  ASSERT_EQ(r.kind, ParsedRequest::Kind::kCommand) << r.error;
  EXPECT_EQ(r.command.kind, Kind::kExplore);
  EXPECT_EQ(r.name, "explore");
  EXPECT_EQ(r.command.policy, planning::ExplorationPolicy::kFigureEight);
  EXPECT_EQ(r.command.max_images, 8);
  EXPECT_EQ(r.command.max_steps, 40);
  // Without limits: 0, the explore.* keys decide.
  const ParsedRequest d = parse(R"({"cmd":"explore","policy":"star"})");
  ASSERT_EQ(d.kind, ParsedRequest::Kind::kCommand) << d.error;
  EXPECT_EQ(d.command.policy, planning::ExplorationPolicy::kStar);
  EXPECT_EQ(d.command.max_images, 0);
  EXPECT_EQ(d.command.max_steps, 0);
}

TEST(ControlProtocol, ExploreRefusesAnUnknownPolicyNamingTheChoices) {
  const std::string unknown = invalid(R"({"cmd":"explore","policy":"spiral"})");
  EXPECT_THAT(unknown, HasSubstr("'policy' of 'explore' is \"spiral\""));
  EXPECT_THAT(unknown,
              HasSubstr(R"(expected "seedspreader", "concentric", "figureeight", "random", )"
                        R"("triangle" or "star")"));
  EXPECT_THAT(invalid(R"({"cmd":"explore","policy":"concentrik"})"),
              HasSubstr("did you mean \"concentric\"?"));
  EXPECT_THAT(invalid(R"({"cmd":"explore"})"), HasSubstr("policy"));
  EXPECT_THAT(invalid(R"({"cmd":"explore","policy":"star","max_images":0})"),
              HasSubstr("'max_images' of 'explore' is 0 images: out of range, expected 1"));
  EXPECT_THAT(invalid(R"({"cmd":"explore","policy":"star","max_steps":2.5})"),
              HasSubstr("'max_steps' of 'explore' must be a whole number, got 2.5"));
  EXPECT_THAT(invalid(R"({"cmd":"explore","policy":"star","images":5})"),
              HasSubstr("unknown argument 'images' for 'explore': expected policy, max_images, "
                        "max_steps"));
}

TEST(ControlProtocol, StatusShowsTheExplorationAndWhyItEnded) {
  DaemonStatus s;
  EXPECT_TRUE(status_to_json(s, -1)["explore"]["policy"].is_null());
  EXPECT_TRUE(status_to_json(s, -1)["explore"]["stop"].is_null());
  s.explore.policy = planning::ExplorationPolicy::kTriangle;
  s.explore.stop = ExploreStop::kUnsafe;
  s.explore.stop_clearance_m = 0.3;
  s.explore.images = 12;
  s.explore.steps = 30;
  s.explore.count = 1;
  const auto x = status_to_json(s, -1)["explore"];
  EXPECT_EQ(x["policy"], "triangle");
  EXPECT_EQ(x["stop"], "unsafe");
  EXPECT_THAT(x["message"].get<std::string>(), HasSubstr("stereo bumper"));
  EXPECT_EQ(x["images"], 12);
  EXPECT_DOUBLE_EQ(x["stop_clearance_m"].get<double>(), 0.3);
  EXPECT_EQ(x["active"], false);
}

TEST(ControlProtocol, GotoCarriesTheGoalInSiUnits) {
  const ParsedRequest g = parse(R"({"cmd":"goto","x":3.0,"y":-1.5,"heading_deg":90})");
  ASSERT_EQ(g.kind, ParsedRequest::Kind::kCommand) << g.error;
  EXPECT_EQ(g.command.kind, Kind::kGoto);
  EXPECT_DOUBLE_EQ(g.command.x_m, 3.0);
  EXPECT_DOUBLE_EQ(g.command.y_m, -1.5);
  EXPECT_TRUE(g.command.has_heading);
  EXPECT_NEAR(g.command.heading_rad, std::numbers::pi / 2, 1e-12);
  const ParsedRequest no_heading = parse(R"({"cmd":"goto","x":1,"y":2})");
  ASSERT_EQ(no_heading.kind, ParsedRequest::Kind::kCommand) << no_heading.error;
  EXPECT_FALSE(no_heading.command.has_heading);
  EXPECT_DOUBLE_EQ(no_heading.command.x_m, 1.0);  // integers are numbers too
}

TEST(ControlProtocol, TeleopCarriesSpeedSteeringAndTheDeadMan) {
  const ParsedRequest t = parse(R"({"cmd":"teleop","speed":0.3,"steering_deg":-10})");
  ASSERT_EQ(t.kind, ParsedRequest::Kind::kCommand) << t.error;
  EXPECT_EQ(t.command.kind, Kind::kTeleop);
  EXPECT_DOUBLE_EQ(t.command.speed_m_s, 0.3);
  EXPECT_NEAR(t.command.steering_rad, -10.0 * std::numbers::pi / 180.0, 1e-12);
  EXPECT_EQ(t.command.timeout_ns, 300'000'000);
  const ParsedRequest shorter = parse(R"({"cmd":"teleop","speed":0,"timeout_ms":100})");
  ASSERT_EQ(shorter.kind, ParsedRequest::Kind::kCommand) << shorter.error;
  EXPECT_EQ(shorter.command.timeout_ns, 100'000'000);
  EXPECT_DOUBLE_EQ(shorter.command.steering_rad, 0.0);
}

TEST(ControlProtocol, MalformedJsonSaysWhereAndWhatIsExpected) {
  const std::string e = invalid(R"({"cmd":"status")");
  EXPECT_THAT(e, HasSubstr("malformed JSON"));
  EXPECT_THAT(e, HasSubstr("column"));
  EXPECT_THAT(e, HasSubstr("expected one JSON object per line"));
  EXPECT_THAT(invalid("status"), HasSubstr("malformed JSON"));
  EXPECT_THAT(invalid(""), HasSubstr("malformed JSON"));
  EXPECT_THAT(invalid("{\"cmd\":\"st\xff\"}"), HasSubstr("malformed JSON"));  // not UTF-8
  EXPECT_THAT(invalid(R"({"cmd":"status"} {"cmd":"stats"})"), HasSubstr("malformed JSON"));
}

TEST(ControlProtocol, NumbersBeyondADoubleAreMalformed) {
  EXPECT_THAT(invalid(R"({"cmd":"goto","x":1e400,"y":0})"), HasSubstr("malformed JSON"));
}

TEST(ControlProtocol, ARequestMustBeAnObject) {
  EXPECT_THAT(invalid("[1,2]"), HasSubstr("a request must be a JSON object like"));
  EXPECT_THAT(invalid("[1,2]"), HasSubstr("got array [1,2]"));
  EXPECT_THAT(invalid("42"), HasSubstr("got 42"));
  EXPECT_THAT(invalid(R"("status")"), HasSubstr("got string \"status\""));
}

TEST(ControlProtocol, TheIdMustBeANonNegativeInteger) {
  EXPECT_THAT(invalid(R"({"id":-1,"cmd":"status"})"),
              HasSubstr("'id' must be a non-negative integer (it is echoed in the reply), got -1"));
  EXPECT_THAT(invalid(R"({"id":"a","cmd":"status"})"), HasSubstr("got string \"a\""));
  EXPECT_THAT(invalid(R"({"id":1.5,"cmd":"status"})"), HasSubstr("got 1.5"));
  EXPECT_EQ(*parse(R"({"id":18446744073709551615,"cmd":"status"})").id,
            std::numeric_limits<uint64_t>::max());
}

TEST(ControlProtocol, TheIdIsEchoedEvenWhenTheRestIsWrong) {
  const ParsedRequest r = parse(R"({"id":9,"cmd":"fly"})");
  EXPECT_EQ(r.kind, ParsedRequest::Kind::kError);
  ASSERT_TRUE(r.id.has_value());
  EXPECT_EQ(*r.id, 9u);
}

TEST(ControlProtocol, MissingOrNonStringCommandListsTheCommands) {
  const std::string missing = invalid(R"({"id":1})");
  EXPECT_THAT(missing, HasSubstr("missing 'cmd'"));
  EXPECT_THAT(missing,
              HasSubstr("status, stats, watch, teach, map, record, goto, repeat, stop, reset, "
                        "teleop"));
  EXPECT_THAT(invalid(R"({"cmd":3})"), HasSubstr("'cmd' must be a string"));
  EXPECT_THAT(invalid(R"({"cmd":3})"), HasSubstr("got 3"));
}

TEST(ControlProtocol, UnknownCommandSuggestsTheNearestOne) {
  const std::string e = invalid(R"({"cmd":"stauts"})");
  EXPECT_THAT(e, HasSubstr("unknown command \"stauts\" (did you mean 'status'?)"));
  EXPECT_THAT(e, HasSubstr("expected one of status"));
  EXPECT_THAT(invalid(R"({"cmd":"telop"})"), HasSubstr("did you mean 'teleop'?"));
  EXPECT_THAT(invalid(R"({"cmd":"RESET"})"), HasSubstr("did you mean 'reset'?"));
  EXPECT_THAT(invalid(R"({"cmd":"fly"})"), Not(HasSubstr("did you mean")));
}

TEST(ControlProtocol, UnknownArgumentsAreNamedWithTheCommand) {
  const std::string e = invalid(R"({"cmd":"teleop","speeed":0.2})");
  EXPECT_THAT(e, HasSubstr("unknown argument 'speeed' for 'teleop' (did you mean 'speed'?)"));
  EXPECT_THAT(e, HasSubstr("expected speed, steering_deg, timeout_ms"));
  EXPECT_THAT(invalid(R"({"cmd":"stop","force":true})"),
              HasSubstr("'stop' takes no arguments, got 'force'"));
  EXPECT_THAT(invalid(R"({"cmd":"status","verbose":1})"), HasSubstr("'status' takes no arguments"));
}

TEST(ControlProtocol, TeachNeedsAStartOrStopAction) {
  EXPECT_THAT(invalid(R"({"cmd":"teach"})"),
              HasSubstr("'teach' needs 'action' (\"start\" or \"stop\"), e.g. "));
  EXPECT_THAT(invalid(R"({"cmd":"teach","action":1})"),
              HasSubstr("'action' of 'teach' must be a string: \"start\" or \"stop\", got 1"));
  EXPECT_THAT(invalid(R"({"cmd":"teach","action":"strat"})"),
              HasSubstr("'action' of 'teach' is \"strat\": expected \"start\" or \"stop\" (did you "
                        "mean \"start\"?)"));
}

TEST(ControlProtocol, GotoArgumentsAreCheckedForPresenceTypeAndRange) {
  EXPECT_THAT(invalid(R"({"cmd":"goto","x":1})"),
              HasSubstr("'goto' needs 'y' (a number, m), e.g. "));
  EXPECT_THAT(invalid(R"({"cmd":"goto","x":"3","y":1})"),
              HasSubstr("'x' of 'goto' must be a number (m), got string \"3\""));
  EXPECT_THAT(invalid(R"({"cmd":"goto","x":true,"y":1})"),
              HasSubstr("'x' of 'goto' must be a number (m), got boolean true"));
  EXPECT_THAT(invalid(R"({"cmd":"goto","x":null,"y":1})"), HasSubstr("got null"));
  EXPECT_THAT(invalid(R"({"cmd":"goto","x":1,"y":20000})"),
              HasSubstr("'y' of 'goto' is 20000 m: out of range, expected -10000 to 10000 m"));
  EXPECT_THAT(
      invalid(R"({"cmd":"goto","x":1,"y":2,"heading_deg":400})"),
      HasSubstr("'heading_deg' of 'goto' is 400 deg: out of range, expected -360 to 360 deg"));
}

TEST(ControlProtocol, NonFiniteNumbersAreRefused) {
  json request = {{"cmd", "goto"}, {"x", std::nan("")}, {"y", 1.0}};
  const ParsedRequest nan = interpret_request(request);
  EXPECT_EQ(nan.kind, ParsedRequest::Kind::kError);
  EXPECT_THAT(nan.error, HasSubstr("'x' of 'goto' must be a finite number (m), got nan"));
  request = {{"cmd", "teleop"}, {"speed", std::numeric_limits<double>::infinity()}};
  EXPECT_THAT(interpret_request(request).error,
              HasSubstr("'speed' of 'teleop' must be a finite number (m/s), got inf"));
}

TEST(ControlProtocol, TeleopLimitsComeFromTheConfiguration) {
  ProtocolLimits limits;
  limits.max_speed_m_s = 0.8;
  limits.max_steering_deg = 35.0;
  EXPECT_THAT(parse_request(R"({"cmd":"teleop","speed":1.2})", limits).error,
              HasSubstr("'speed' of 'teleop' is 1.2 m/s: out of range, expected -0.8 to 0.8 m/s "
                        "(robot.max_speed_m_s)"));
  EXPECT_THAT(parse_request(R"({"cmd":"teleop","speed":0.1,"steering_deg":-36})", limits).error,
              HasSubstr("expected -35 to 35 deg (robot.max_steer_deg)"));
  EXPECT_THAT(invalid(R"({"cmd":"teleop","speed":0.1,"timeout_ms":500})"),
              HasSubstr("'timeout_ms' of 'teleop' is 500 ms: out of range, expected 1 to 300 ms "
                        "(the dead man)"));
  EXPECT_THAT(invalid(R"({"cmd":"teleop"})"), HasSubstr("'teleop' needs 'speed' (a number, m/s)"));
}

TEST(ControlProtocol, MapRequestsAreCheckedAndCarryTheirPathForTheServer) {
  const ParsedRequest save = parse(R"({"id":3,"cmd":"map","action":"save","path":"/tmp/a.map"})");
  EXPECT_EQ(save.kind, ParsedRequest::Kind::kMap);
  EXPECT_EQ(save.map_action, MapAction::kSave);
  EXPECT_EQ(save.map_path, "/tmp/a.map");
  EXPECT_EQ(save.name, "map save");
  EXPECT_EQ(save.id, 3u);
  const ParsedRequest load = parse(R"({"cmd":"map","action":"load","path":"lab.map"})");
  EXPECT_EQ(load.kind, ParsedRequest::Kind::kMap);
  EXPECT_EQ(load.map_action, MapAction::kLoad);
  EXPECT_EQ(load.map_path, "lab.map");
  EXPECT_THAT(invalid(R"({"cmd":"map","action":"save"})"), HasSubstr("'map' needs 'path'"));
  EXPECT_THAT(
      invalid(R"({"cmd":"map","action":"save","path":""})"),
      HasSubstr("'path' of 'map' must be a non-empty string (a file path), got string \"\""));
  EXPECT_THAT(invalid(R"({"cmd":"map","action":"save","path":7})"),
              HasSubstr("'path' of 'map' must be a non-empty string (a file path), got 7"));
  EXPECT_THAT(invalid(R"({"cmd":"map","action":"sav","path":"x"})"),
              HasSubstr("expected \"save\" or \"load\" (did you mean \"save\"?)"));
  EXPECT_THAT(invalid(R"({"cmd":"map","action":"load","path":"a\u0000b"})"),
              HasSubstr("'path' of 'map' contains a NUL character"));
  const std::string long_path(5000, 'a');
  EXPECT_THAT(invalid(R"({"cmd":"map","action":"load","path":")" + long_path + "\"}"),
              HasSubstr("'path' of 'map' is 5000 bytes long: expected at most 4096"));
}

TEST(ControlProtocol, RecordRequestsAreCheckedAndCarryTheirDirectoryForTheServer) {
  const ParsedRequest start = parse(R"({"id":4,"cmd":"record","action":"start","dir":"run1"})");
  EXPECT_EQ(start.kind, ParsedRequest::Kind::kRecord);
  EXPECT_EQ(start.record_action, RecordAction::kStart);
  EXPECT_EQ(start.record_dir, "run1");
  EXPECT_EQ(start.name, "record start");
  EXPECT_EQ(start.id, 4u);
  const ParsedRequest stop = parse(R"({"cmd":"record","action":"stop"})");
  EXPECT_EQ(stop.kind, ParsedRequest::Kind::kRecord);
  EXPECT_EQ(stop.record_action, RecordAction::kStop);
  EXPECT_TRUE(stop.record_dir.empty());
  EXPECT_EQ(stop.name, "record stop");

  EXPECT_THAT(invalid(R"({"cmd":"record"})"),
              HasSubstr("'record' needs 'action' (\"start\" or \"stop\"), e.g. "
                        R"({"cmd":"record","action":"start","dir":"run1"})"));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"strat","dir":"x"})"),
              HasSubstr("expected \"start\" or \"stop\" (did you mean \"start\"?)"));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"start"})"),
              HasSubstr("'record start' needs 'dir' (a directory path), e.g. "
                        R"({"cmd":"record","action":"start","dir":"run1"})"));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"start","dir":""})"),
              HasSubstr("'dir' of 'record start' must be a non-empty string (a directory path), "
                        "got string \"\""));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"start","dir":["a"]})"),
              HasSubstr("'dir' of 'record start' must be a non-empty string (a directory path), "
                        "got array [\"a\"]"));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"start","dir":"a\u0000b"})"),
              HasSubstr("'dir' of 'record start' contains a NUL character"));
  const std::string long_dir(5000, 'a');
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"start","dir":")" + long_dir + "\"}"),
              HasSubstr("'dir' of 'record start' is 5000 bytes long: expected at most 4096"));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"stop","dir":"run1"})"),
              HasSubstr("'record stop' takes no 'dir'"));
  EXPECT_THAT(invalid(R"({"cmd":"record","action":"start","path":"run1"})"),
              HasSubstr("unknown argument 'path' for 'record': expected action, dir"));
}

TEST(ControlProtocol, StatusJsonSaysWhetherAndWhereItRecords) {
  DaemonStatus s;
  s.mode = Mode::kIdle;
  EXPECT_TRUE(status_to_json(s, -1)["recording"].is_null());
  const auto j = status_to_json(s, -1, RecordingStatus{"/var/lib/scooterd/run1", 120, 7, 2});
  EXPECT_EQ(j["recording"]["dir"], "/var/lib/scooterd/run1");
  EXPECT_EQ(j["recording"]["can_frames"], 120);
  EXPECT_EQ(j["recording"]["pairs"], 7);
  EXPECT_EQ(j["recording"]["dropped"], 2);
}

TEST(ControlProtocol, OverlongLinesAreRefusedBeforeParsing) {
  const std::string line(kMaxRequestBytes + 1, ' ');
  const ParsedRequest r = parse(line);
  EXPECT_EQ(r.kind, ParsedRequest::Kind::kError);
  EXPECT_EQ(r.error_kind, ErrorKind::kTooLong);
  EXPECT_THAT(r.error, HasSubstr("longer than 65536 bytes"));
}

TEST(ControlProtocol, DeeplyNestedJsonIsJustAnotherBadRequest) {
  const std::string deep = std::string(20000, '[') + std::string(20000, ']');
  EXPECT_THAT(invalid(deep), HasSubstr("a request must be a JSON object"));
  EXPECT_THAT(invalid(deep), HasSubstr("got array of 1 nested values"));
  const std::string deep_arg = R"({"cmd":"goto","x":)" + deep + R"(,"y":0})";
  EXPECT_THAT(invalid(deep_arg), HasSubstr("'x' of 'goto' must be a number (m), got array of 1"));
}

TEST(ControlProtocol, RepliesAreOneJsonObjectPerLine) {
  const std::string ok = reply_ok(5, {{"cmd", "stop"}});
  ASSERT_FALSE(ok.empty());
  EXPECT_EQ(ok.back(), '\n');
  EXPECT_EQ(ok.find('\n'), ok.size() - 1);
  const json parsed_ok = json::parse(ok);
  EXPECT_EQ(parsed_ok["id"], 5);
  EXPECT_EQ(parsed_ok["ok"], true);
  EXPECT_EQ(parsed_ok["cmd"], "stop");
  EXPECT_EQ(ok.rfind("{\"id\":5,\"ok\":true", 0), 0u);  // id and ok first, for people reading

  const json error = json::parse(reply_error(std::nullopt, ErrorKind::kBusy, "daemon busy\nx"));
  EXPECT_TRUE(error["id"].is_null());
  EXPECT_EQ(error["ok"], false);
  EXPECT_EQ(error["error"], "daemon busy\nx");  // escaped: still one line
  EXPECT_EQ(error["error_kind"], "busy");
  EXPECT_EQ(refusal_message("teach start", "teach starts only from IDLE"),
            "'teach start' refused by the daemon: teach starts only from IDLE");
}

TEST(ControlProtocol, StatusJsonNamesModeHealthAndCause) {
  DaemonStatus s;
  s.mode = Mode::kFault;
  s.health_bits = (1u << static_cast<int>(Health::kOdometryStale)) |
                  (1u << static_cast<int>(Health::kHeadStale));
  s.action = Action::kBrakeAndLatch;
  s.cause = Health::kOdometryStale;
  s.cycles = 12;
  s.odometry_age_ns = -1;
  const auto j = status_to_json(s, 2'000'000);
  EXPECT_EQ(j["mode"], "FAULT");
  EXPECT_EQ(j["cause"], "odometry stale");
  EXPECT_EQ(j["action"], "brake-and-latch");
  EXPECT_EQ(j["health"], json::array({"odometry stale", "head state stale"}));
  EXPECT_TRUE(j["odometry_age_ms"].is_null());
  EXPECT_DOUBLE_EQ(j["status_age_ms"].get<double>(), 2.0);
  EXPECT_THAT(j["line"].get<std::string>(), HasSubstr("FAULT: odometry stale"));

  DaemonStatus fine;
  fine.mode = Mode::kIdle;
  fine.odometry_age_ns = 3'000'000;
  const auto k = status_to_json(fine, -1);
  EXPECT_TRUE(k["cause"].is_null());
  EXPECT_TRUE(k["status_age_ms"].is_null());
  EXPECT_DOUBLE_EQ(k["odometry_age_ms"].get<double>(), 3.0);
  EXPECT_TRUE(k["health"].empty());
}

TEST(ControlProtocol, StatsJsonHasEveryStageAndTheCanCounters) {
  rt::ExecutiveStats st;
  st.period_ns = 50'000'000;
  st.cycles = 100;
  st.deadline_misses = 2;
  st.stage_count = 2;
  const char* names[] = {"sense", "actuate"};
  for (size_t i = 0; i < 2; ++i) {
    std::snprintf(st.stages[i].name_chars.data(), st.stages[i].name_chars.size(), "%s", names[i]);
    st.stages[i].budget_ns = 1'000'000;
    st.stages[i].duration.p50_ns = 100'000;
    st.stages[i].duration.p99_ns = 400'000;
    st.stages[i].duration.max_ns = 1'200'000;
    st.stages[i].overruns = 1;
  }
  DaemonStatus s;
  s.can_bus.rx_frames = 500;
  s.can_rx.odometry.bad_crc = 3;
  const auto j = stats_to_json(st, s, 20480);
  ASSERT_EQ(j["stages"].size(), 2u);
  EXPECT_EQ(j["stages"][0]["name"], "sense");
  EXPECT_DOUBLE_EQ(j["stages"][0]["budget_ms"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["stages"][1]["p99_ms"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(j["stages"][1]["max_ms"].get<double>(), 1.2);
  EXPECT_EQ(j["stages"][1]["overruns"], 1);
  EXPECT_EQ(j["deadline_misses"], 2);
  EXPECT_EQ(j["can"]["rx_frames"], 500);
  EXPECT_EQ(j["can"]["odometry"]["bad_crc"], 3);
  EXPECT_EQ(j["can"]["rejected"], 3);
  EXPECT_TRUE(j["camera"].is_null());
  EXPECT_DOUBLE_EQ(j["process"]["peak_rss_mb"].get<double>(), 20.0);
  EXPECT_TRUE(j["process"]["locked_mb"].is_null());  // not known: null, never left out
  EXPECT_DOUBLE_EQ(stats_to_json(st, s, 20480, 5120)["process"]["locked_mb"].get<double>(), 5.0);
}

TEST(ControlProtocol, StatsCarryTheCameraCountersWhenThereIsACamera) {
  DaemonStatus s;
  s.has_camera = true;
  s.camera_state = drivers::CameraState::kLost;
  s.camera.frames = 40;
  s.camera.reopens = 2;
  s.stereo_pairs = 38;
  s.stereo_failures = 1;
  const auto j = stats_to_json(rt::ExecutiveStats{}, s, 1024);
  ASSERT_TRUE(j["camera"].is_object());
  EXPECT_EQ(j["camera"]["state"], "lost");
  EXPECT_EQ(j["camera"]["frames"], 40);
  EXPECT_EQ(j["camera"]["reopens"], 2);
  EXPECT_EQ(j["camera"]["stereo_pairs"], 38);
  EXPECT_EQ(j["camera"]["stereo_failures"], 1);
}

TEST(ControlSuggest, PrefersAnUnambiguousPrefixThenFewEdits) {
  const std::array<std::string_view, 4> words = {"status", "stats", "stop", "watch"};
  EXPECT_EQ(suggest("wat", words), "watch");
  EXPECT_EQ(suggest("stauts", words), "status");  // a swap of neighbours is one edit
  EXPECT_EQ(suggest("stp", words), "stop");
  EXPECT_EQ(suggest("st", words), "");  // ambiguous prefix, too short to guess
  EXPECT_EQ(suggest("teleport", words), "");
  EXPECT_EQ(suggest("", words), "");
}

}  // namespace
}  // namespace scooter::app
