// The control socket's protocol (DESIGN.md section 12): one JSON object per line each way.
// Parsing is a pure function from a request line to what the server must do with it (hand a
// command to the loop, answer a query itself, or reply with an error that says what was wrong,
// where, and what was expected). The replies are built here too, so server, scooterctl and
// tests agree on every field.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "app/commands.hpp"
#include "app/control_suggest.hpp"
#include "app/daemon.hpp"
#include "rt/executive_stats.hpp"

namespace scooter::app {

// A request line longer than this is answered with an error and the connection closed.
inline constexpr size_t kMaxRequestBytes = 64 * 1024;

// The ranges a request's arguments are checked against (from the configuration).
struct ProtocolLimits {
  double max_speed_m_s = 1.0;          // robot.max_speed_m_s
  double max_steering_deg = 40.0;      // robot.max_steer_deg
  double max_goal_coordinate_m = 1e4;  // |x| and |y| of a goal; the map bounds come with the map
  int64_t teleop_timeout_ns = 300'000'000;  // the dead man: the longest a teleop request lasts
};

// Requests the server answers itself, from its snapshots of the loop's status and statistics.
enum class Query : uint8_t { kStatus, kStats, kWatch };

// Why a request was not done; carried in the reply as "error_kind".
enum class ErrorKind : uint8_t {
  kInvalid,      // malformed JSON, unknown command, missing or bad argument
  kUnavailable,  // a command this server cannot do (map save/load without a state directory)
  kFailed,       // a valid request that could not be carried out (a map file missing, corrupt)
  kRefused,      // the loop refused it in the current mode (its reason follows)
  kBusy,         // the loop did not take or answer it in time
  kTooLong,      // a line over kMaxRequestBytes (the connection is closed)
  kTooManyClients,
};
std::string_view to_string(ErrorKind kind);

// map save|load: the server does the file work itself (map save with the loop's map hold).
enum class MapAction : uint8_t { kSave, kLoad };

// record start DIR|stop: the server switches the recorder itself (app/recording.hpp).
enum class RecordAction : uint8_t { kStart, kStop };

struct ParsedRequest {
  enum class Kind : uint8_t { kCommand, kQuery, kMap, kRecord, kError };
  Kind kind = Kind::kError;
  std::optional<uint64_t> id;               // echoed in the reply; null when absent or not readable
  std::string name;                         // "teach start", "goto", ...: for messages
  DaemonCommand command;                    // kCommand; command.id is the server's to assign
  Query query = Query::kStatus;             // kQuery
  MapAction map_action = MapAction::kSave;  // kMap
  std::string map_path;                     // kMap: as given (resolved by the server)
  RecordAction record_action = RecordAction::kStart;  // kRecord
  std::string record_dir;                      // kRecord start: as given (resolved by the server)
  ErrorKind error_kind = ErrorKind::kInvalid;  // kError
  std::string error;                           // kError: what, where, expected
};

// One request line (without its newline). Never throws.
ParsedRequest parse_request(std::string_view line, const ProtocolLimits& limits = {});
// The same for a request already parsed as JSON (any value, not only objects). Never throws.
ParsedRequest interpret_request(const nlohmann::json& request, const ProtocolLimits& limits = {});

// The command names a request may carry, in the order the help lists them.
std::span<const std::string_view> command_names();

// Reply lines, each ending in '\n': {"id":N,"ok":true,...fields} or
// {"id":N,"ok":false,"error":"...","error_kind":"invalid"}. `fields` must be an object.
using ReplyId = std::optional<uint64_t>;
std::string reply_ok(ReplyId id,
                     const nlohmann::ordered_json& fields = nlohmann::ordered_json::object());
std::string reply_error(ReplyId id, ErrorKind kind, std::string_view message);
// The loop refused a command: "'teach start' refused by the daemon: teach starts only from IDLE".
std::string refusal_message(std::string_view name, std::string_view reason);

// What the status says about a recording (`record start`, `--record`).
struct RecordingStatus {
  std::string directory;
  uint64_t can_frames = 0;  // received and sent, written to can.log
  uint64_t pairs = 0;       // stereo pairs written
  uint64_t dropped = 0;     // CAN frames and pairs the writer could not take
};

// Snapshots as JSON. status_age_ns: how long ago the server last saw a new status (-1: never).
// recording: "recording" is null without one.
nlohmann::ordered_json status_to_json(const DaemonStatus& status, int64_t status_age_ns,
                                      const std::optional<RecordingStatus>& recording = {});
// Per stage budget, p50, p99, max, overruns; the loop's figures; the CAN counters from the
// status; the camera (null: none in this build); the process's peak resident set size and
// the size of its mappings under mlockall (VmLck; locked_kb < 0: unknown, null).
nlohmann::ordered_json stats_to_json(const rt::ExecutiveStats& stats, const DaemonStatus& status,
                                     int64_t peak_rss_kb, int64_t locked_kb = -1);

}  // namespace scooter::app
