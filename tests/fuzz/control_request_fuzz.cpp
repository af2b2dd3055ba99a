// Fuzz target: the control socket's request parser (app/control_protocol.*, DESIGN.md section
// 12). Any request line becomes a command, a query, a map request or an error reply, never an
// exception or a crash. An error has a message and a kind the parser may give (too_long exactly
// for lines over 64 KiB), and its reply is one JSON line. What is accepted is in range (finite,
// within the limits) and survives a round trip: the request written back from the parsed values
// parses to the same values. A map path resolves inside the state directory or is refused with
// MapStoreError, a recording directory likewise with RecordingError, never anything else.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <string_view>

#include "app/control_protocol.hpp"
#include "app/map_store.hpp"
#include "app/recording.hpp"
#include "planning/exploration.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using scooter::app::DaemonCommand;
using scooter::app::ErrorKind;
using scooter::app::MapAction;
using scooter::app::ParsedRequest;
using scooter::app::Query;
using scooter::app::RecordAction;
using Kind = DaemonCommand::Kind;
using nlohmann::json;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
const std::string kStateDir = "/var/lib/scooterd";

bool close_to(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(1.0, std::max(std::abs(a), std::abs(b)));
}

// The request a parsed command or map request stands for, as a client would write it.
json request_of(const ParsedRequest& r) {
  json j;
  if (r.id) j["id"] = *r.id;
  if (r.kind == ParsedRequest::Kind::kMap) {
    j["cmd"] = "map";
    j["action"] = r.map_action == MapAction::kSave ? "save" : "load";
    j["path"] = r.map_path;
    return j;
  }
  if (r.kind == ParsedRequest::Kind::kRecord) {
    j["cmd"] = "record";
    j["action"] = r.record_action == RecordAction::kStart ? "start" : "stop";
    if (r.record_action == RecordAction::kStart) j["dir"] = r.record_dir;
    return j;
  }
  if (r.kind == ParsedRequest::Kind::kQuery) {
    j["cmd"] = r.query == Query::kStatus ? "status" : r.query == Query::kStats ? "stats" : "watch";
    return j;
  }
  const DaemonCommand& c = r.command;
  switch (c.kind) {
    case Kind::kTeachStart:
    case Kind::kTeachStop:
      j["cmd"] = "teach";
      j["action"] = c.kind == Kind::kTeachStart ? "start" : "stop";
      break;
    case Kind::kRepeat:
      j["cmd"] = "repeat";
      break;
    case Kind::kStop:
      j["cmd"] = "stop";
      break;
    case Kind::kReset:
      j["cmd"] = "reset";
      break;
    case Kind::kRelocalize:
      j["cmd"] = "relocalize";
      break;
    case Kind::kGoto:
      j["cmd"] = "goto";
      j["x"] = c.x_m;
      j["y"] = c.y_m;
      if (c.has_heading) j["heading_deg"] = c.heading_rad * kDegPerRad;
      break;
    case Kind::kTeleop:
      j["cmd"] = "teleop";
      j["speed"] = c.speed_m_s;
      j["steering_deg"] = c.steering_rad * kDegPerRad;
      j["timeout_ms"] = static_cast<double>(c.timeout_ns) * 1e-6;
      break;
    case Kind::kExplore:
      j["cmd"] = "explore";
      j["policy"] = scooter::planning::to_string(c.policy);
      if (c.max_images > 0) j["max_images"] = c.max_images;
      if (c.max_steps > 0) j["max_steps"] = c.max_steps;
      break;
    case Kind::kSetPose:
      j["cmd"] = "pose";
      j["x"] = c.x_m;
      j["y"] = c.y_m;
      j["heading_deg"] = c.heading_rad * kDegPerRad;
      break;
    case Kind::kMapHold:
      FUZZ_CHECK(false, "the parser never makes a map hold (the server does)");
  }
  return j;
}

void check_command(const ParsedRequest& r, const scooter::app::ProtocolLimits& limits) {
  const DaemonCommand& c = r.command;
  FUZZ_CHECK(!r.name.empty(), "a command has a name for messages");
  FUZZ_CHECK(c.id == 0, "the command id is the server's to assign");
  if (c.kind == Kind::kGoto || c.kind == Kind::kSetPose) {
    FUZZ_CHECK(std::isfinite(c.x_m) && std::isfinite(c.y_m), "a goal is finite");
    FUZZ_CHECK(std::abs(c.x_m) <= limits.max_goal_coordinate_m &&
                   std::abs(c.y_m) <= limits.max_goal_coordinate_m,
               "a goal is within the coordinate bound");
    FUZZ_CHECK(std::abs(c.heading_rad) <= 2.0 * std::numbers::pi + 1e-9,
               "a heading is within +-360 deg");
  }
  if (c.kind == Kind::kTeleop) {
    FUZZ_CHECK(std::abs(c.speed_m_s) <= limits.max_speed_m_s, "teleop speed within the limit");
    FUZZ_CHECK(std::abs(c.steering_rad * kDegPerRad) <= limits.max_steering_deg + 1e-9,
               "teleop steering within the limit");
    FUZZ_CHECK(c.timeout_ns > 0 && c.timeout_ns <= limits.teleop_timeout_ns,
               "the teleop dead man is positive and at most the configured one");
  }
}

void check_round_trip(const ParsedRequest& r, const scooter::app::ProtocolLimits& limits) {
  const std::string line = request_of(r).dump();
  const ParsedRequest again = scooter::app::parse_request(line, limits);
  if (again.kind != r.kind) {
    std::fprintf(stderr, "written back as %s: %s\n", line.c_str(), again.error.c_str());
  }
  FUZZ_CHECK(again.kind == r.kind, "the written-back request parses to the same kind");
  FUZZ_CHECK(again.id == r.id, "and the same id");
  FUZZ_CHECK(again.name == r.name, "and the same name");
  if (r.kind == ParsedRequest::Kind::kMap) {
    FUZZ_CHECK(again.map_action == r.map_action && again.map_path == r.map_path,
               "and the same map action and path");
  } else if (r.kind == ParsedRequest::Kind::kRecord) {
    FUZZ_CHECK(again.record_action == r.record_action && again.record_dir == r.record_dir,
               "and the same record action and directory");
  } else if (r.kind == ParsedRequest::Kind::kQuery) {
    FUZZ_CHECK(again.query == r.query, "and the same query");
  } else {
    const DaemonCommand& a = r.command;
    const DaemonCommand& b = again.command;
    FUZZ_CHECK(a.kind == b.kind, "and the same command");
    FUZZ_CHECK(close_to(a.x_m, b.x_m) && close_to(a.y_m, b.y_m), "and the same goal");
    FUZZ_CHECK(a.has_heading == b.has_heading && close_to(a.heading_rad, b.heading_rad),
               "and the same heading");
    FUZZ_CHECK(close_to(a.speed_m_s, b.speed_m_s) && close_to(a.steering_rad, b.steering_rad),
               "and the same teleop request");
    FUZZ_CHECK(std::abs(a.timeout_ns - b.timeout_ns) <= 1, "and the same dead man");
  }
}

void check_map_path(const ParsedRequest& r) {
  FUZZ_CHECK(!r.map_path.empty() && r.map_path.size() <= 4096, "a map path is 1..4096 bytes");
  FUZZ_CHECK(r.map_path.find('\0') == std::string::npos, "a map path has no NUL");
  try {
    const std::string file = scooter::app::resolve_map_path(r.map_path, kStateDir);
    FUZZ_CHECK(file.starts_with(kStateDir + "/") && file.size() > kStateDir.size() + 1,
               "a resolved map path is a file inside the state directory");
    FUZZ_CHECK(file.find("/../") == std::string::npos && !file.ends_with("/.."),
               "a resolved map path has no '..' left");
    scooter::fuzz::note("map %s -> %s", r.map_path.c_str(), file.c_str());
  } catch (const scooter::app::MapStoreError& e) {
    FUZZ_CHECK(e.kind() == scooter::app::MapStoreError::Kind::kPath,
               "a map path is refused as a path");
    FUZZ_CHECK(e.what()[0] != '\0', "the refusal says why");
    scooter::fuzz::note("map path refused: %s", e.what());
  }
}

void check_record_dir(const ParsedRequest& r) {
  if (r.record_action == RecordAction::kStop) {
    FUZZ_CHECK(r.record_dir.empty(), "record stop has no directory");
    return;
  }
  FUZZ_CHECK(!r.record_dir.empty() && r.record_dir.size() <= 4096,
             "a recording directory is 1..4096 bytes");
  FUZZ_CHECK(r.record_dir.find('\0') == std::string::npos, "a recording directory has no NUL");
  try {
    const std::string dir = scooter::app::resolve_record_dir(r.record_dir, kStateDir);
    FUZZ_CHECK(dir.starts_with(kStateDir + "/") && dir.size() > kStateDir.size() + 1,
               "a resolved recording directory is inside the state directory");
    FUZZ_CHECK(dir.find("/../") == std::string::npos && !dir.ends_with("/.."),
               "a resolved recording directory has no '..' left");
    scooter::fuzz::note("record %s -> %s", r.record_dir.c_str(), dir.c_str());
  } catch (const scooter::app::RecordingError& e) {
    FUZZ_CHECK(e.kind() == scooter::app::RecordingError::Kind::kPath,
               "a recording directory is refused as a path");
    FUZZ_CHECK(e.what()[0] != '\0', "the refusal says why");
    scooter::fuzz::note("recording directory refused: %s", e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  scooter::app::ProtocolLimits limits;
  limits.max_speed_m_s = 1.2;
  limits.max_steering_deg = 35.0;
  // Any exception escapes: libFuzzer reports it as a crash (parse_request never throws).
  const ParsedRequest r = scooter::app::parse_request(line, limits);
  switch (r.kind) {
    case ParsedRequest::Kind::kError: {
      FUZZ_CHECK(!r.error.empty(), "an error says what was wrong");
      FUZZ_CHECK(r.error_kind == ErrorKind::kInvalid || r.error_kind == ErrorKind::kTooLong,
                 "the parser's errors are invalid or too_long");
      FUZZ_CHECK((r.error_kind == ErrorKind::kTooLong) == (size > scooter::app::kMaxRequestBytes),
                 "too_long exactly for lines over the limit");
      const std::string reply = scooter::app::reply_error(r.id, r.error_kind, r.error);
      FUZZ_CHECK(!reply.empty() && reply.back() == '\n' && reply.find('\n') == reply.size() - 1,
                 "an error reply is one line");
      const json parsed = json::parse(reply, nullptr, false);
      FUZZ_CHECK(parsed.is_object() && parsed["ok"] == false &&
                     parsed["error_kind"] == std::string(scooter::app::to_string(r.error_kind)),
                 "an error reply is JSON with ok false and its kind");
      scooter::fuzz::note("refused (%s): %s", std::string(to_string(r.error_kind)).c_str(),
                          r.error.c_str());
      return 0;
    }
    case ParsedRequest::Kind::kCommand:
      check_command(r, limits);
      break;
    case ParsedRequest::Kind::kMap:
      FUZZ_CHECK(r.name == "map save" || r.name == "map load", "a map request is named");
      check_map_path(r);
      break;
    case ParsedRequest::Kind::kRecord:
      FUZZ_CHECK(r.name == "record start" || r.name == "record stop", "a record request is named");
      check_record_dir(r);
      break;
    case ParsedRequest::Kind::kQuery:
      break;
  }
  FUZZ_CHECK(size <= scooter::app::kMaxRequestBytes, "nothing over the limit is accepted");
  check_round_trip(r, limits);
  const std::string reply = scooter::app::reply_ok(r.id);
  const json parsed = json::parse(reply, nullptr, false);
  FUZZ_CHECK(parsed.is_object() && parsed["ok"] == true, "an ok reply is JSON");
  FUZZ_CHECK(r.id ? parsed["id"] == *r.id : parsed["id"].is_null(), "the reply echoes the id");
  scooter::fuzz::note("accepted: %s",
                      request_of(r).dump(-1, ' ', false, json::error_handler_t::replace).c_str());
  return 0;
}
