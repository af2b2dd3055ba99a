// The control socket's server (DESIGN.md section 12): an ordinary thread (never the loop)
// serving JSON lines to several clients with poll(). It is the one consumer of the loop's
// status, statistics and command results, and the one producer of its commands; it keeps the
// newest status and statistics as snapshots that any thread may read (the supervisor's
// systemd status line, for one).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "app/control_protocol.hpp"
#include "app/daemon.hpp"
#include "app/map_store.hpp"
#include "app/recording.hpp"
#include "config/config.hpp"
#include "rt/executive_stats.hpp"

namespace scooter::app {

struct ControlServerOptions {
  std::string socket_path = "/run/scooterd/control.sock";  // control.socket
  ProtocolLimits limits;
  size_t max_line_bytes = kMaxRequestBytes;
  size_t max_clients = 16;
  // A client that has this much unsent output (it does not read) is disconnected.
  size_t max_output_bytes = 1 << 20;
  // No answer from the loop within this time: "daemon busy".
  int64_t command_timeout_ns = 1'000'000'000;
  // `watch` sends a status line this often.
  int64_t watch_interval_ns = 500'000'000;
  // After an oversized line: how long the rest of the client's input is read and discarded
  // (so the client reads the error and then end-of-file, not a reset) before closing.
  int64_t close_drain_ns = 1'000'000'000;
  // How often the thread wakes to collect the loop's answers while one is awaited (or a watch
  // update or a close is due), and otherwise to refresh the status and statistics snapshots.
  int64_t poll_interval_ns = 5'000'000;
  int64_t idle_poll_interval_ns = 100'000'000;
  // map save|load: the state directory and what a repeat plan is built with; nullopt: the
  // server answers them "unavailable".
  std::optional<MapStoreOptions> maps;
  // record start DIR|stop: the switch between the loop and its bus and camera (it outlives the
  // server) and the directory a DIR is taken in (paths.state_dir); nullptr or an empty
  // directory: the server answers them "unavailable".
  RecordingSwitch* recording = nullptr;
  std::string state_dir;
};

// control.socket, the teleop/goal limits from robot.max_speed_m_s and robot.max_steer_deg, and
// the map store (paths.state_dir and the map, stereo, planning and gaze keys); the recording
// switch is the caller's to set.
ControlServerOptions control_server_options(const config::Config& config);

// What the server has done, for tests and the log.
struct ControlServerCounters {
  uint64_t clients_accepted = 0;
  uint64_t clients_refused = 0;  // over max_clients
  uint64_t requests = 0;
  uint64_t errors = 0;    // error replies of any kind
  uint64_t commands = 0;  // handed to the loop
  uint64_t busy = 0;      // queue full or no answer in time
  uint64_t oversized = 0;
  uint64_t clients_dropped = 0;  // output not read, input flood
  uint64_t maps_saved = 0;
  uint64_t maps_loaded = 0;
  uint64_t recordings_started = 0;
  uint64_t recordings_stopped = 0;
};

class ControlServer {
 public:
  // Creates the socket: the parent directory must exist; a stale socket (nobody listening) is
  // replaced, a live one or a file that is not a socket is an error; mode 0660. Throws
  // std::runtime_error naming the path, the step that failed and why.
  ControlServer(Daemon& daemon, ControlServerOptions options);
  // Stops the thread and removes the socket (if it is still ours).
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Starts the serving thread; it runs until stop() or destruction.
  void start();
  void stop();

  const std::string& socket_path() const { return options_.socket_path; }

  // Any thread: the newest status and statistics the server has taken from the loop.
  DaemonStatus status() const;
  rt::ExecutiveStats stats() const;
  ControlServerCounters counters() const;

 private:
  struct Client;
  struct Pending;
  class Worker;

  void run();

  Daemon& daemon_;
  ControlServerOptions options_;
  std::unique_ptr<MapStore> maps_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;
  uint64_t socket_inode_ = 0;
  uint64_t socket_device_ = 0;
  std::thread thread_;
  std::atomic<bool> stop_{false};

  mutable std::mutex snapshot_mutex_;
  DaemonStatus status_;
  rt::ExecutiveStats stats_;
  ControlServerCounters counters_;
};

}  // namespace scooter::app
