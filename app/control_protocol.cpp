// Request parsing and reply building of the control socket (see control_protocol.hpp). Every
// error message names what was wrong, where (the command and argument), and what was expected.
#include "app/control_protocol.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>

#include "app/control_suggest.hpp"
#include "app/event_log.hpp"

namespace scooter::app {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

constexpr std::array<std::string_view, 14> kAllCommands = {
    "status", "stats", "watch", "teach",  "map",        "record",  "goto",
    "repeat", "stop",  "reset", "teleop", "relocalize", "explore", "pose"};

constexpr std::array<std::string_view, 1> kTeachArgs = {"action"};
constexpr std::array<std::string_view, 2> kMapArgs = {"action", "path"};
constexpr std::array<std::string_view, 2> kRecordArgs = {"action", "dir"};
constexpr std::array<std::string_view, 3> kGotoArgs = {"x", "y", "heading_deg"};
constexpr std::array<std::string_view, 3> kExploreArgs = {"policy", "max_images", "max_steps"};
// planning::to_string of the six policies (2003 V), in the paper's order.
constexpr std::array<std::string_view, 6> kExplorePolicies = {
    "seedspreader", "concentric", "figureeight", "random", "triangle", "star"};
constexpr std::array<std::string_view, 3> kPoseArgs = {"x", "y", "heading_deg"};
constexpr std::array<std::string_view, 3> kTeleopArgs = {"speed", "steering_deg", "timeout_ms"};

constexpr size_t kMaxMapPathBytes = 4096;  // PATH_MAX

constexpr std::string_view kRequestExample = R"({"id":1,"cmd":"status"})";

// The arguments a command takes (empty: none) and an example request for messages.
struct CommandSpec {
  std::span<const std::string_view> args;
  std::string_view example;
};

CommandSpec spec_of(std::string_view cmd) {
  if (cmd == "teach") return {kTeachArgs, R"({"cmd":"teach","action":"start"})"};
  if (cmd == "map") return {kMapArgs, R"({"cmd":"map","action":"save","path":"lab.map"})"};
  if (cmd == "record") return {kRecordArgs, R"({"cmd":"record","action":"start","dir":"run1"})"};
  if (cmd == "goto") return {kGotoArgs, R"({"cmd":"goto","x":3.0,"y":1.5,"heading_deg":90})"};
  if (cmd == "explore") {
    return {kExploreArgs, R"({"cmd":"explore","policy":"concentric","max_images":50})"};
  }
  if (cmd == "pose") return {kPoseArgs, R"({"cmd":"pose","x":3.0,"y":1.8,"heading_deg":0})"};
  if (cmd == "teleop") return {kTeleopArgs, R"({"cmd":"teleop","speed":0.3,"steering_deg":10})"};
  return {{}, {}};
}

std::string join(std::span<const std::string_view> words, std::string_view separator) {
  std::string out;
  for (size_t i = 0; i < words.size(); ++i) {
    if (i > 0) out += separator;
    out += words[i];
  }
  return out;
}

// A value as it appeared in the request, shortened for a message.
std::string dumped(const json& value) {
  std::string text = value.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}

// The same with its type: 'string "3"', 'array [1,2]', '-1'.
// Nested containers are not dumped: dump() recurses, and a 64 KiB line of '[' nests 64k deep,
// enough to overflow the server thread's stack.
std::string show(const json& value) {
  if (value.is_structured()) {
    const bool flat =
        std::none_of(value.begin(), value.end(), [](const json& e) { return e.is_structured(); });
    if (!flat) return fmt::format("{} of {} nested values", value.type_name(), value.size());
  }
  const std::string text = dumped(value);
  if (value.is_string()) return "string " + text;
  if (value.is_number()) return text;
  return std::string(value.type_name()) + (value.is_null() ? "" : " " + text);
}

std::string format_number(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  return fmt::format("{:g}", value);
}

// Collects the first error; the checks after it see failed() and do nothing more.
class Checker {
 public:
  explicit Checker(ParsedRequest& out) : out_(out) {}

  bool failed() const { return out_.kind == ParsedRequest::Kind::kError && !out_.error.empty(); }

  void fail(std::string message, ErrorKind kind = ErrorKind::kInvalid) {
    if (failed()) return;
    out_.kind = ParsedRequest::Kind::kError;
    out_.error_kind = kind;
    out_.error = std::move(message);
  }

  // A number argument within [lo, hi]; nullopt when absent (an error if required) or bad.
  std::optional<double> number(const json& request, std::string_view cmd, std::string_view key,
                               std::string_view unit, bool required, double lo, double hi,
                               std::string_view source = {}) {
    if (failed()) return std::nullopt;
    const auto it = request.find(key);
    if (it == request.end()) {
      if (required) {
        fail(fmt::format("'{}' needs '{}' (a number, {}), e.g. {}", cmd, key, unit,
                         spec_of(cmd).example));
      }
      return std::nullopt;
    }
    if (!it->is_number()) {
      fail(fmt::format("'{}' of '{}' must be a number ({}), got {}", key, cmd, unit, show(*it)));
      return std::nullopt;
    }
    const double value = it->get<double>();
    if (!std::isfinite(value)) {
      fail(fmt::format("'{}' of '{}' must be a finite number ({}), got {}", key, cmd, unit,
                       format_number(value)));
      return std::nullopt;
    }
    if (value < lo || value > hi) {
      fail(fmt::format("'{}' of '{}' is {} {}: out of range, expected {} to {} {}{}", key, cmd,
                       format_number(value), unit, format_number(lo), format_number(hi), unit,
                       source.empty() ? std::string() : fmt::format(" ({})", source)));
      return std::nullopt;
    }
    return value;
  }

  // A string argument that must be one of `choices`.
  std::optional<std::string_view> choice(const json& request, std::string_view cmd,
                                         std::string_view key,
                                         std::span<const std::string_view> choices) {
    if (failed()) return std::nullopt;
    std::string expected;
    for (size_t i = 0; i < choices.size(); ++i) {
      if (i > 0) expected += i + 1 == choices.size() ? " or " : ", ";
      expected += fmt::format("\"{}\"", choices[i]);
    }
    const auto it = request.find(key);
    if (it == request.end()) {
      fail(fmt::format("'{}' needs '{}' ({}), e.g. {}", cmd, key, expected, spec_of(cmd).example));
      return std::nullopt;
    }
    if (!it->is_string()) {
      fail(fmt::format("'{}' of '{}' must be a string: {}, got {}", key, cmd, expected, show(*it)));
      return std::nullopt;
    }
    const auto& text = it->get_ref<const std::string&>();
    for (const std::string_view c : choices) {
      if (text == c) return c;
    }
    const std::string_view near = suggest(text, choices);
    fail(fmt::format("'{}' of '{}' is {}: expected {}{}", key, cmd, dumped(*it), expected,
                     near.empty() ? std::string() : fmt::format(" (did you mean \"{}\"?)", near)));
    return std::nullopt;
  }

 private:
  ParsedRequest& out_;
};

void parse_id(const json& request, ParsedRequest& out, Checker& check) {
  const auto it = request.find("id");
  if (it == request.end()) return;
  if (it->is_number_unsigned()) {
    out.id = it->get<uint64_t>();
    return;
  }
  if (it->is_number_integer() && it->get<int64_t>() >= 0) {
    out.id = static_cast<uint64_t>(it->get<int64_t>());
    return;
  }
  check.fail(fmt::format("'id' must be a non-negative integer (it is echoed in the reply), got {}",
                         show(*it)));
}

// Every key besides id and cmd must be an argument of the command.
void check_arguments(const json& request, std::string_view cmd, Checker& check) {
  const CommandSpec spec = spec_of(cmd);
  for (const auto& [key, value] : request.items()) {
    if (key == "id" || key == "cmd") continue;
    if (std::find(spec.args.begin(), spec.args.end(), key) != spec.args.end()) continue;
    if (spec.args.empty()) {
      check.fail(fmt::format("'{}' takes no arguments, got '{}'", cmd, key));
      return;
    }
    const std::string_view near = suggest(key, spec.args);
    check.fail(
        fmt::format("unknown argument '{}' for '{}'{}: expected {}", key, cmd,
                    near.empty() ? std::string() : fmt::format(" (did you mean '{}'?)", near),
                    join(spec.args, ", ")));
    return;
  }
}

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

void parse_command(const json& request, std::string_view cmd, const ProtocolLimits& limits,
                   ParsedRequest& out, Checker& check) {
  using Kind = DaemonCommand::Kind;
  out.kind = ParsedRequest::Kind::kCommand;
  out.name = cmd;
  auto query = [&](Query q) {
    out.kind = ParsedRequest::Kind::kQuery;
    out.query = q;
  };
  if (cmd == "status") return query(Query::kStatus);
  if (cmd == "stats") return query(Query::kStats);
  if (cmd == "watch") return query(Query::kWatch);
  if (cmd == "repeat") {
    out.command.kind = Kind::kRepeat;
  } else if (cmd == "stop") {
    out.command.kind = Kind::kStop;
  } else if (cmd == "reset") {
    out.command.kind = Kind::kReset;
  } else if (cmd == "relocalize") {
    out.command.kind = Kind::kRelocalize;
  } else if (cmd == "teach") {
    constexpr std::array<std::string_view, 2> kActions = {"start", "stop"};
    const auto action = check.choice(request, cmd, "action", kActions);
    if (!action) return;
    out.command.kind = *action == "start" ? Kind::kTeachStart : Kind::kTeachStop;
    out.name = fmt::format("teach {}", *action);
  } else if (cmd == "map") {
    constexpr std::array<std::string_view, 2> kActions = {"save", "load"};
    const auto action = check.choice(request, cmd, "action", kActions);
    if (!action) return;
    out.name = fmt::format("map {}", *action);
    const auto it = request.find("path");
    if (it == request.end()) {
      return check.fail(
          fmt::format("'map' needs 'path' (a file path), e.g. {}", spec_of(cmd).example));
    }
    if (!it->is_string() || it->get_ref<const std::string&>().empty()) {
      return check.fail(fmt::format(
          "'path' of 'map' must be a non-empty string (a file path), got {}", show(*it)));
    }
    const std::string& path = it->get_ref<const std::string&>();
    if (path.size() > kMaxMapPathBytes) {
      return check.fail(fmt::format("'path' of 'map' is {} bytes long: expected at most {}",
                                    path.size(), kMaxMapPathBytes));
    }
    if (path.find('\0') != std::string::npos) {
      return check.fail("'path' of 'map' contains a NUL character: expected a file path");
    }
    out.kind = ParsedRequest::Kind::kMap;
    out.map_action = *action == "save" ? MapAction::kSave : MapAction::kLoad;
    out.map_path = path;
  } else if (cmd == "record") {
    constexpr std::array<std::string_view, 2> kActions = {"start", "stop"};
    const auto action = check.choice(request, cmd, "action", kActions);
    if (!action) return;
    out.name = fmt::format("record {}", *action);
    const auto it = request.find("dir");
    if (*action == "stop") {
      if (it != request.end()) {
        return check.fail(
            "'record stop' takes no 'dir' (it stops the recording that runs), e.g. "
            R"({"cmd":"record","action":"stop"})");
      }
      out.kind = ParsedRequest::Kind::kRecord;
      out.record_action = RecordAction::kStop;
      return;
    }
    if (it == request.end()) {
      return check.fail(fmt::format("'record start' needs 'dir' (a directory path), e.g. {}",
                                    spec_of(cmd).example));
    }
    if (!it->is_string() || it->get_ref<const std::string&>().empty()) {
      return check.fail(fmt::format(
          "'dir' of 'record start' must be a non-empty string (a directory path), got {}",
          show(*it)));
    }
    const std::string& dir = it->get_ref<const std::string&>();
    if (dir.size() > kMaxMapPathBytes) {
      return check.fail(fmt::format("'dir' of 'record start' is {} bytes long: expected at most {}",
                                    dir.size(), kMaxMapPathBytes));
    }
    if (dir.find('\0') != std::string::npos) {
      return check.fail(
          "'dir' of 'record start' contains a NUL character: expected a directory path");
    }
    out.kind = ParsedRequest::Kind::kRecord;
    out.record_action = RecordAction::kStart;
    out.record_dir = dir;
  } else if (cmd == "goto") {
    const double bound = limits.max_goal_coordinate_m;
    const auto x = check.number(request, cmd, "x", "m", true, -bound, bound);
    const auto y = check.number(request, cmd, "y", "m", true, -bound, bound);
    const auto heading = check.number(request, cmd, "heading_deg", "deg", false, -360.0, 360.0);
    if (check.failed()) return;
    out.command.kind = Kind::kGoto;
    out.command.x_m = *x;
    out.command.y_m = *y;
    out.command.has_heading = heading.has_value();
    out.command.heading_rad = heading.value_or(0.0) * kRadPerDeg;
  } else if (cmd == "explore") {
    const auto policy = check.choice(request, cmd, "policy", kExplorePolicies);
    const auto images = check.number(request, cmd, "max_images", "images", false, 1.0, 100000.0,
                                     "explore.max_images");
    const auto steps = check.number(request, cmd, "max_steps", "actions", false, 1.0, 10000000.0,
                                    "explore.max_steps");
    if (check.failed()) return;
    const auto whole = [&](std::string_view key, const std::optional<double>& value) {
      if (!value || *value == std::floor(*value)) return true;
      check.fail(fmt::format("'{}' of 'explore' must be a whole number, got {}", key,
                             format_number(*value)));
      return false;
    };
    if (!whole("max_images", images) || !whole("max_steps", steps)) return;
    out.command.kind = Kind::kExplore;
    out.command.policy = *planning::parse_exploration_policy(*policy);
    out.command.max_images = images ? static_cast<int>(*images) : 0;
    out.command.max_steps = steps ? static_cast<int>(*steps) : 0;
  } else if (cmd == "pose") {
    // The operator's pose (issue 10 item 7: after an uncertain relocalization); all three.
    const double bound = limits.max_goal_coordinate_m;
    const auto x = check.number(request, cmd, "x", "m", true, -bound, bound);
    const auto y = check.number(request, cmd, "y", "m", true, -bound, bound);
    const auto heading = check.number(request, cmd, "heading_deg", "deg", true, -360.0, 360.0);
    if (check.failed()) return;
    out.command.kind = Kind::kSetPose;
    out.command.x_m = *x;
    out.command.y_m = *y;
    out.command.has_heading = true;
    out.command.heading_rad = *heading * kRadPerDeg;
  } else if (cmd == "teleop") {
    const double max_timeout_ms = static_cast<double>(limits.teleop_timeout_ns) * 1e-6;
    const auto speed = check.number(request, cmd, "speed", "m/s", true, -limits.max_speed_m_s,
                                    limits.max_speed_m_s, "robot.max_speed_m_s");
    const auto steering =
        check.number(request, cmd, "steering_deg", "deg", false, -limits.max_steering_deg,
                     limits.max_steering_deg, "robot.max_steer_deg");
    const auto timeout =
        check.number(request, cmd, "timeout_ms", "ms", false, 1.0, max_timeout_ms, "the dead man");
    if (check.failed()) return;
    out.command.kind = Kind::kTeleop;
    out.command.speed_m_s = *speed;
    out.command.steering_rad = steering.value_or(0.0) * kRadPerDeg;
    out.command.timeout_ns =
        timeout ? static_cast<int64_t>(*timeout * 1e6) : limits.teleop_timeout_ns;
  }
}

}  // namespace

std::string_view to_string(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kInvalid:
      return "invalid";
    case ErrorKind::kUnavailable:
      return "unavailable";
    case ErrorKind::kFailed:
      return "failed";
    case ErrorKind::kRefused:
      return "refused";
    case ErrorKind::kBusy:
      return "busy";
    case ErrorKind::kTooLong:
      return "too_long";
    case ErrorKind::kTooManyClients:
      return "too_many_clients";
  }
  return "unknown";
}

std::span<const std::string_view> command_names() {
  return kAllCommands;
}

ParsedRequest interpret_request(const json& request, const ProtocolLimits& limits) {
  ParsedRequest out;
  Checker check(out);
  if (!request.is_object()) {
    check.fail(fmt::format("a request must be a JSON object like {}, got {}", kRequestExample,
                           show(request)));
    return out;
  }
  parse_id(request, out, check);
  if (check.failed()) return out;
  const auto cmd = request.find("cmd");
  if (cmd == request.end()) {
    check.fail(fmt::format("missing 'cmd': expected one of {}, e.g. {}", join(kAllCommands, ", "),
                           kRequestExample));
    return out;
  }
  if (!cmd->is_string()) {
    check.fail(fmt::format("'cmd' must be a string, one of {}; got {}", join(kAllCommands, ", "),
                           show(*cmd)));
    return out;
  }
  const std::string& name = cmd->get_ref<const std::string&>();
  if (std::find(kAllCommands.begin(), kAllCommands.end(), name) == kAllCommands.end()) {
    const std::string_view near = suggest(name, kAllCommands);
    check.fail(
        fmt::format("unknown command {}{}: expected one of {}", dumped(*cmd),
                    near.empty() ? std::string() : fmt::format(" (did you mean '{}'?)", near),
                    join(kAllCommands, ", ")));
    return out;
  }
  check_arguments(request, name, check);
  if (check.failed()) return out;
  parse_command(request, name, limits, out, check);
  return out;
}

ParsedRequest parse_request(std::string_view line, const ProtocolLimits& limits) {
  if (line.size() > kMaxRequestBytes) {
    ParsedRequest out;
    out.error_kind = ErrorKind::kTooLong;
    out.error = fmt::format("request line of {} bytes is longer than {} bytes", line.size(),
                            kMaxRequestBytes);
    return out;
  }
  json request;
  try {
    request = json::parse(line);
  } catch (const json::parse_error& e) {
    // nlohmann's text starts with "[json.exception.parse_error.101] parse error at ...".
    std::string detail = e.what();
    if (const size_t at = detail.find("] "); at != std::string::npos)
      detail = detail.substr(at + 2);
    ParsedRequest out;
    out.error = fmt::format("malformed JSON ({}): expected one JSON object per line, e.g. {}",
                            detail, kRequestExample);
    return out;
  } catch (const json::exception& e) {  // e.g. a number too large for a double
    std::string detail = e.what();
    if (const size_t at = detail.find("] "); at != std::string::npos)
      detail = detail.substr(at + 2);
    ParsedRequest out;
    out.error = fmt::format("malformed JSON ({}): numbers must be finite doubles", detail);
    return out;
  }
  return interpret_request(request, limits);
}

std::string reply_ok(ReplyId id, const ordered_json& fields) {
  ordered_json reply;
  reply["id"] = id ? ordered_json(*id) : ordered_json(nullptr);
  reply["ok"] = true;
  for (const auto& [key, value] : fields.items()) reply[key] = value;
  return reply.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
}

std::string reply_error(ReplyId id, ErrorKind kind, std::string_view message) {
  ordered_json reply;
  reply["id"] = id ? ordered_json(*id) : ordered_json(nullptr);
  reply["ok"] = false;
  reply["error"] = message;
  reply["error_kind"] = to_string(kind);
  return reply.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
}

std::string refusal_message(std::string_view name, std::string_view reason) {
  return fmt::format("'{}' refused by the daemon: {}", name,
                     reason.empty() ? std::string_view("no reason given") : reason);
}

ordered_json status_to_json(const DaemonStatus& s, int64_t status_age_ns,
                            const std::optional<RecordingStatus>& recording) {
  ordered_json out;
  out["mode"] = to_string(s.mode);
  out["action"] = to_string(s.action);
  out["cause"] =
      s.action != Action::kNone ? ordered_json(to_string(s.cause)) : ordered_json(nullptr);
  ordered_json health = ordered_json::array();
  for (int i = 0; i < kHealthCount; ++i) {
    if ((s.health_bits >> i) & 1u) health.push_back(to_string(static_cast<Health>(i)));
  }
  out["health"] = std::move(health);
  out["health_bits"] = s.health_bits;
  out["cycles"] = s.cycles;
  out["deadline_misses"] = s.deadline_misses;
  out["odometry_age_ms"] = s.odometry_age_ns >= 0
                               ? ordered_json(static_cast<double>(s.odometry_age_ns) * 1e-6)
                               : ordered_json(nullptr);
  out["travel_m"] = s.travel_m;
  out["manual"] = s.manual;
  out["can_state"] = drivers::to_string(s.can_state);
  out["map_points"] = s.map_points;
  out["stereo_pairs"] = s.stereo_pairs;
  out["repeat_ready"] = s.repeat_ready;
  out["goal"] = {
      {"arrived", s.arrived},
      {"missed", s.missed_goal},
      {"miss_m", s.missed_goal ? ordered_json(s.goal_miss_m) : ordered_json(nullptr)},
      {"tolerance_m", s.goal_tolerance_m},
      {"fault", s.missed_goal ? ordered_json(missed_goal_message(s.goal_miss_m, s.goal_tolerance_m))
                              : ordered_json(nullptr)}};
  out["status_age_ms"] = status_age_ns >= 0
                             ? ordered_json(static_cast<double>(status_age_ns) * 1e-6)
                             : ordered_json(nullptr);
  if (recording) {
    out["recording"] = {{"dir", recording->directory},
                        {"can_frames", recording->can_frames},
                        {"pairs", recording->pairs},
                        {"dropped", recording->dropped}};
  } else {
    out["recording"] = nullptr;
  }
  {
    const Relocalization& r = s.relocalization;
    using State = Relocalization::State;
    const bool pose = r.state == State::kTrusted || r.state == State::kUncertain;
    ordered_json j;
    j["state"] = to_string(r.state);
    j["message"] = relocalization_message(r.state);
    j["trusted"] = r.state == State::kTrusted;
    j["count"] = r.count;
    j["x_m"] = pose ? ordered_json(r.pose.mean(0)) : ordered_json(nullptr);
    j["y_m"] = pose ? ordered_json(r.pose.mean(1)) : ordered_json(nullptr);
    j["heading_deg"] =
        pose ? ordered_json(r.pose.mean(2) * 180.0 / std::numbers::pi) : ordered_json(nullptr);
    j["sigma_m"] = pose ? ordered_json(r.sigma_m) : ordered_json(nullptr);
    j["heading_sigma_deg"] =
        pose ? ordered_json(r.heading_sigma_rad * 180.0 / std::numbers::pi) : ordered_json(nullptr);
    j["images"] = r.images;
    j["landmarks"] = r.inliers;
    out["relocalization"] = std::move(j);
    out["visual_map_loaded"] = s.visual_map_loaded;
    out["pose_source"] = to_string(s.pose_source);
    out["pose_trusted"] = is_trusted(s.pose_source);
    out["drive_refusal"] =
        s.pose_refusal.empty() ? ordered_json(nullptr) : ordered_json(s.pose_refusal);
    out["teach_images"] = s.teach_images;
  }
  {
    // Exploration (issue 10 item 6): the one under way, or the last one and why it ended.
    const ExploreStatus& x = s.explore;
    ordered_json j;
    j["active"] = x.active;
    j["policy"] = x.count > 0 || x.active ? ordered_json(planning::to_string(x.policy))
                                          : ordered_json(nullptr);
    j["stop"] =
        x.stop != ExploreStop::kNone ? ordered_json(to_string(x.stop)) : ordered_json(nullptr);
    j["message"] = x.stop != ExploreStop::kNone ? ordered_json(explore_stop_message(x.stop))
                                                : ordered_json(nullptr);
    j["images"] = x.images;
    j["steps"] = x.steps;
    j["max_images"] = x.max_images;
    j["max_steps"] = x.max_steps;
    j["stop_clearance_m"] =
        x.stop == ExploreStop::kUnsafe ? ordered_json(x.stop_clearance_m) : ordered_json(nullptr);
    j["count"] = x.count;
    out["explore"] = std::move(j);
  }
  out["line"] = status_line(s);
  return out;
}

namespace {

const char* camera_state_name(drivers::CameraState state) {
  switch (state) {
    case drivers::CameraState::kStopped:
      return "stopped";
    case drivers::CameraState::kStreaming:
      return "streaming";
    case drivers::CameraState::kStalled:
      return "stalled";
    case drivers::CameraState::kLost:
      return "lost";
  }
  return "unknown";
}

ordered_json latency_json(const rt::LatencySummary& l) {
  return {{"p50", rt::ns_to_ms(l.p50_ns)},
          {"p99", rt::ns_to_ms(l.p99_ns)},
          {"max", rt::ns_to_ms(l.max_ns)}};
}

ordered_json rx_json(const drivers::RxCounts& c) {
  return {{"accepted", c.accepted},
          {"wrong_dlc", c.wrong_dlc},
          {"bad_crc", c.bad_crc},
          {"repeated_counter", c.repeated_counter},
          {"lost", c.lost}};
}

}  // namespace

ordered_json stats_to_json(const rt::ExecutiveStats& st, const DaemonStatus& status,
                           int64_t peak_rss_kb, int64_t locked_kb) {
  ordered_json out;
  out["period_ms"] = rt::ns_to_ms(st.period_ns);
  out["cycles"] = st.cycles;
  out["deadline_misses"] = st.deadline_misses;
  out["consecutive_deadline_misses"] = st.consecutive_deadline_misses;
  out["skipped_periods"] = st.skipped_periods;
  out["late_cycles"] = st.late_cycles;
  out["wake_latency_ms"] = latency_json(st.wake_latency);
  out["cycle_ms"] = latency_json(st.cycle_duration);
  ordered_json stages = ordered_json::array();
  for (size_t i = 0; i < st.stage_count && i < st.stages.size(); ++i) {
    const rt::StageStats& s = st.stages[i];
    stages.push_back({{"name", std::string(s.name())},
                      {"budget_ms", rt::ns_to_ms(s.budget_ns)},
                      {"p50_ms", rt::ns_to_ms(s.duration.p50_ns)},
                      {"p99_ms", rt::ns_to_ms(s.duration.p99_ns)},
                      {"max_ms", rt::ns_to_ms(s.duration.max_ns)},
                      {"overruns", s.overruns},
                      {"skips", s.skips},
                      {"runs", s.runs},
                      {"critical", s.critical}});
  }
  out["stages"] = std::move(stages);
  const drivers::CanStats& bus = status.can_bus;
  const drivers::CanReceiverCounts& rx = status.can_rx;
  out["can"] = {{"state", drivers::to_string(status.can_state)},
                {"rx_frames", bus.rx_frames},
                {"tx_frames", bus.tx_frames},
                {"rx_dropped", bus.rx_dropped},
                {"tx_dropped", bus.tx_dropped},
                {"tx_errors", bus.tx_errors},
                {"bus_errors", bus.bus_errors},
                {"malformed", bus.malformed},
                {"reconnects", bus.reconnects},
                {"write_failures", status.can_write_failures},
                {"rejected", rx.rejected()},
                {"unknown_id", rx.unknown_id},
                {"odometry", rx_json(rx.odometry)},
                {"head_state", rx_json(rx.head_state)}};
  if (status.has_camera) {
    const drivers::CameraStats& cam = status.camera;
    out["camera"] = {{"state", camera_state_name(status.camera_state)},
                     {"frames", cam.frames},
                     {"dropped", cam.dropped},
                     {"pairing_failures", cam.pairing_failures},
                     {"buffer_errors", cam.buffer_errors},
                     {"reopens", cam.reopens},
                     {"stalls", cam.stalls},
                     {"stereo_pairs", status.stereo_pairs},
                     {"stereo_failures", status.stereo_failures}};
  } else {
    out["camera"] = nullptr;  // camera.uri = "none": a key that does not apply is null
  }
  out["process"] = {
      {"peak_rss_mb", static_cast<double>(peak_rss_kb) / 1024.0},
      {"locked_mb", locked_kb < 0 ? ordered_json(nullptr)
                                  : ordered_json(static_cast<double>(locked_kb) / 1024.0)}};
  return out;
}

}  // namespace scooter::app
