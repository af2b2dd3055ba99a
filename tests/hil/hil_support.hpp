// What the HIL tests share: spawning the programs under test, waiting for them, talking to
// scooterd's control socket (through scooterctl or raw), and playing the vehicle's ECU on the
// mock CAN bus. Header-only; each test is its own program with its own checks.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/can_protocol.hpp"

extern char** environ;

namespace scooter::hil {

using namespace std::chrono_literals;
using nlohmann::json;

inline int& failures() {
  static int count = 0;
  return count;
}

inline void check(bool ok, const std::string& what) {
  std::printf("%s: %s\n", ok ? "ok  " : "FAIL", what.c_str());
  std::fflush(stdout);
  if (!ok) ++failures();
}

inline std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

inline int64_t monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Starts args[0] with stdin from /dev/null and stdout/stderr to the files; -1 on failure.
inline pid_t spawn(const std::vector<std::string>& args, const std::string& out,
                   const std::string& err) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

// Exit status (128 + signal when killed), or -1 when it did not end within the limit (then
// it is killed).
inline int wait_exit(pid_t pid, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    std::this_thread::sleep_for(5ms);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;
}

inline bool connectable(const std::string& path, int type) {
  const int fd = socket(AF_UNIX, type | SOCK_CLOEXEC, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof(a.sun_path) - 1);
  const bool ok = connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0;
  close(fd);
  return ok;
}

inline bool eventually(const std::function<bool()>& done, std::chrono::milliseconds limit,
                       std::chrono::milliseconds poll = 20ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(poll);
  }
  return done();
}

// A fresh directory under /tmp, removed by the test at the end.
inline std::string make_temp_dir(const char* tag) {
  std::string pattern = std::string("/tmp/scooter-") + tag + "-XXXXXX";  // mkdtemp template
  if (mkdtemp(pattern.data()) == nullptr) {
    std::perror("mkdtemp");
    std::exit(1);
  }
  return pattern;
}

// A raw connection to the control socket: JSON lines both ways.
class Raw {
 public:
  explicit Raw(const std::string& path) {
    fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof(a.sun_path) - 1);
    ok_ = connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0;
  }
  ~Raw() { close(fd_); }
  Raw(const Raw&) = delete;
  Raw& operator=(const Raw&) = delete;
  bool ok() const { return ok_; }
  void send_all(const std::string& bytes) {
    size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += static_cast<size_t>(n);
    }
  }
  // The next reply line, or nullopt at end of file / after the limit.
  std::optional<json> line(std::chrono::milliseconds limit = 10s) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (const size_t nl = buffer_.find('\n'); nl != std::string::npos) {
        json j = json::parse(buffer_.substr(0, nl), nullptr, false);
        buffer_.erase(0, nl + 1);
        return j;
      }
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      char chunk[4096];
      const ssize_t n = recv(fd_, chunk, sizeof(chunk), 0);
      if (n <= 0) {
        eof_ = n == 0;
        return std::nullopt;
      }
      buffer_.append(chunk, static_cast<size_t>(n));
    }
    return std::nullopt;
  }
  // One request, its reply (nullopt: none within the limit).
  std::optional<json> request(const json& req, std::chrono::milliseconds limit = 10s) {
    send_all(req.dump() + "\n");
    return line(limit);
  }
  bool eof() const { return eof_; }

 private:
  int fd_ = -1;
  bool ok_ = false;
  bool eof_ = false;
  std::string buffer_;
};

// The daemon's status and stats over a raw connection (not scooterctl: fast enough to poll).
class Control {
 public:
  explicit Control(std::string socket) : socket_(std::move(socket)) {}
  std::optional<json> call(const std::string& cmd) {
    Raw raw(socket_);
    if (!raw.ok()) return std::nullopt;
    auto reply = raw.request({{"id", 1}, {"cmd", cmd}});
    if (!reply || !reply->is_object() || !reply->value("ok", false)) return std::nullopt;
    return reply;
  }
  std::string mode() {
    const auto r = call("status");
    return r ? (*r)["status"].value("mode", std::string("?")) : "?";
  }
  std::optional<json> status() {
    const auto r = call("status");
    return r ? std::optional<json>((*r)["status"]) : std::nullopt;
  }
  std::optional<json> stats() {
    const auto r = call("stats");
    return r ? std::optional<json>((*r)["stats"]) : std::nullopt;
  }
  const std::string& socket() const { return socket_; }

 private:
  std::string socket_;
};

// The vehicle's side on the mock bus: ODOMETRY and HEAD_STATE at 100 Hz while on; records
// every DRIVE_COMMAND the daemon sends, with the time it arrived.
class FakeEcu {
 public:
  struct Received {
    int64_t t_ns = 0;
    drivers::DriveCommand command;
  };

  explicit FakeEcu(const std::string& can_path) : bus_(drivers::open_can_bus("unix:" + can_path)) {
    thread_ = std::thread([this] { run(); });
  }
  ~FakeEcu() {
    stop_ = true;
    thread_.join();
  }
  FakeEcu(const FakeEcu&) = delete;
  FakeEcu& operator=(const FakeEcu&) = delete;

  void set_on(bool on) { on_ = on; }
  uint64_t drive_commands() const { return drive_commands_; }
  uint64_t odometry_sent() const { return odometry_sent_; }
  uint64_t enabled_drive_commands() const { return enabled_drive_commands_; }
  bool last_drive_enabled() const { return last_drive_enabled_; }
  // The drive commands that arrived at or after t_ns.
  std::vector<Received> drive_commands_since(int64_t t_ns) const {
    std::lock_guard lock(mutex_);
    std::vector<Received> out;
    for (const Received& r : log_) {
      if (r.t_ns >= t_ns) out.push_back(r);
    }
    return out;
  }

 private:
  void run() {
    drivers::CanEncoder encoder;
    std::vector<drivers::CanFrame> rx(256);
    while (!stop_) {
      const int64_t now = monotonic_ns();
      bus_->service(now);
      const size_t n = bus_->read(rx);
      for (size_t i = 0; i < n; ++i) {
        if (rx[i].id != encoder.ids().drive_command) continue;
        ++drive_commands_;
        const drivers::DriveCommand c = drivers::decode_drive_command(rx[i]);
        last_drive_enabled_ = c.enable;
        if (c.enable) ++enabled_drive_commands_;
        std::lock_guard lock(mutex_);
        if (log_.size() < 100'000) log_.push_back({now, c});
      }
      if (on_) {
        if (bus_->write(encoder(drivers::Odometry{}))) ++odometry_sent_;
        bus_->write(encoder(drivers::HeadState{}));
      }
      std::this_thread::sleep_for(10ms);
    }
  }

  std::unique_ptr<drivers::CanBus> bus_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> on_{true};
  std::atomic<uint64_t> drive_commands_{0};
  std::atomic<uint64_t> odometry_sent_{0};
  std::atomic<uint64_t> enabled_drive_commands_{0};
  std::atomic<bool> last_drive_enabled_{false};
  mutable std::mutex mutex_;
  std::vector<Received> log_;
};

}  // namespace scooter::hil
