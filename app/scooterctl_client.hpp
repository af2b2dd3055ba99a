// scooterctl's side of the control socket: connect, send one request line, read the reply
// with a time limit, and render status and statistics replies for people.
#pragma once

#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace scooter::app {

// scooterctl's exit codes.
inline constexpr int kCtlOk = 0;
inline constexpr int kCtlRefused = 1;
inline constexpr int kCtlUsage = 2;
inline constexpr int kCtlUnreachable = 3;

// The daemon cannot be reached: no socket, nobody listening, the connection dropped, or no
// reply in time. The message names the socket and what happened.
class Unreachable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ControlClient {
 public:
  // Connects; throws Unreachable.
  explicit ControlClient(std::string socket_path);
  ~ControlClient();
  ControlClient(const ControlClient&) = delete;
  ControlClient& operator=(const ControlClient&) = delete;

  // Sends text followed by a newline (it must not contain one). Throws Unreachable.
  void send_line(std::string_view text);
  // The next line from the daemon (without its newline); nullopt when none came within
  // `timeout`. Throws Unreachable when the daemon closed the connection.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  // Sends `request` with the next id and returns the reply carrying that id (lines with other
  // ids are skipped). Throws Unreachable when no reply comes within `timeout`.
  nlohmann::json request(nlohmann::json request, std::chrono::milliseconds timeout);

  int fd() const { return fd_; }
  const std::string& socket_path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::string buffer_;
  uint64_t next_id_ = 1;
};

// The status object of a reply as lines for a person ("mode      IDLE", ...).
std::string format_status(const nlohmann::json& status);
// The stats object of a reply: one row per stage, then the loop's figures, CAN counters,
// camera and memory.
std::string format_stats(const nlohmann::json& stats);

}  // namespace scooter::app
