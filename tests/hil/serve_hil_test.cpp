// scooter-sim --serve in separate processes, driven over the mock CAN bus by this program:
//   drive       scooter-canbus + scooter-sim --serve; DRIVE_COMMAND frames at 20 Hz move the
//               scooter (ODOMETRY travel ~ speed x time), it brakes ~100 ms after they stop,
//               bad-CRC / bad-DLC / repeated-counter frames are ignored, stereo pairs arrive in
//               the shm ring; SIGTERM -> exit 0, the ring is removed, the broker's socket kept.
//   own-broker  scooter-sim --serve alone starts a broker, serves, and removes its socket.
//   scooterd    scooter-canbus + scooter-sim --serve + scooterd (config/hil.toml): teleop
//               requests on the control socket drive the scooter; kill -9 of scooterd -> the
//               mock ECU brakes ~100 ms later (its own command timeout).
//   teach-map   scooter-canbus + scooterd (shm camera) + scooter-sim --serve --scenario teach on
//               the partition world: TEACH from the manual bit, the map grows, back to IDLE;
//               map save, then a fresh scooterd: map load (a missing file is an error naming
//               it), repeat accepted on the loaded map.
// Usage: serve_hil_test MODE SCOOTER_CANBUS SCOOTER_SIM SCOOTERD SOURCE_DIR
// Timing margins: the ECU's timeout is 100 ms; a brake is looked for within 100 + 150 ms of
// the last command (bus hops, the 10 ms step and publish period, and a busy 2-core VM), a
// standstill within that plus the braking time v / 1.5 m/s^2 plus 150 ms. Exit 77 (skipped)
// when /dev/shm is missing.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/can_protocol.hpp"
#include "drivers/mock/shm_stereo_camera.hpp"
#include "tests/hil/hil_support.hpp"

extern char** environ;

namespace {

using namespace std::chrono_literals;
using scooter::drivers::CanFrame;
using scooter::drivers::DriveCommand;
using scooter::hil::check;
using scooter::hil::connectable;
using scooter::hil::eventually;
using scooter::hil::failures;
using scooter::hil::monotonic_ns;
using scooter::hil::slurp;

constexpr int64_t kMs = 1'000'000;
constexpr double kSpeed = 0.3;             // m/s commanded
constexpr double kAccel = 0.5;             // the plant's default acceleration limit, m/s^2
constexpr double kBrakeDecel = 1.5;        // the plant's default brake deceleration, m/s^2
constexpr int64_t kTimeoutNs = 100 * kMs;  // the ECU's command timeout
constexpr int64_t kMarginNs = 150 * kMs;

std::vector<pid_t> g_children;  // started and not yet reaped: killed at the end

std::string ms(int64_t ns) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.0f ms", static_cast<double>(ns) * 1e-6);
  return text;
}

pid_t spawn(const std::vector<std::string>& args, const std::string& out, const std::string& err) {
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
  if (rc != 0) return -1;
  g_children.push_back(pid);
  return pid;
}

void reaped(pid_t pid) {
  std::erase(g_children, pid);
}

// Exit status, or -1 when it did not end within the limit (then it is killed).
int wait_exit(pid_t pid, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      reaped(pid);
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    std::this_thread::sleep_for(5ms);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  reaped(pid);
  return -1;
}

struct OdometrySample {
  int64_t t_ns = 0;
  scooter::drivers::Odometry odometry;
};

// The daemon's side of the bus: records every valid ODOMETRY frame with its receive time and
// sends DRIVE_COMMANDs when asked. Single-threaded: pump() does both.
class Client {
 public:
  explicit Client(const std::string& can_path) {
    scooter::drivers::CanBusOptions options;
    options.rx_ids = {encoder_.ids().odometry};
    bus_ = scooter::drivers::open_can_bus("unix:" + can_path, options);
  }

  // Reads what has arrived.
  void poll() {
    std::array<CanFrame, 64> frames{};
    for (;;) {
      bus_->service(monotonic_ns());
      const size_t n = bus_->read(frames);
      for (size_t i = 0; i < n; ++i) {
        auto r = receiver_.receive(frames[i]);
        if (auto* o = std::get_if<scooter::drivers::Odometry>(&r.message)) {
          samples.push_back(
              {frames[i].timestamp_ns > 0 ? frames[i].timestamp_ns : monotonic_ns(), *o});
        }
      }
      if (n < frames.size()) break;
    }
  }

  // For `duration_ns`: polls every millisecond and, every 50 ms (20 Hz, absolute times), writes
  // make() when it gives a frame. Returns the send time of the last frame written (or -1).
  int64_t run(int64_t duration_ns, const std::function<std::optional<CanFrame>()>& make) {
    const int64_t start = monotonic_ns();
    int64_t next_send = start;
    int64_t last_sent = -1;
    while (monotonic_ns() < start + duration_ns) {
      poll();
      if (make && monotonic_ns() >= next_send) {
        if (const auto frame = make()) {
          bus_->write(*frame);
          last_sent = monotonic_ns();
          ++sent;
        }
        next_send += 50 * kMs;
      }
      std::this_thread::sleep_for(1ms);
    }
    poll();
    return last_sent;
  }

  CanFrame drive(double speed, bool enable) {
    return encoder_(
        DriveCommand{.speed_m_s = speed, .steering_rad = 0.0, .enable = enable, .brake = !enable});
  }
  uint32_t drive_id() const { return encoder_.ids().drive_command; }

  // The newest sample at or before t (nullptr if none).
  const OdometrySample* at(int64_t t) const {
    const OdometrySample* found = nullptr;
    for (const auto& s : samples) {
      if (s.t_ns <= t) found = &s;
    }
    return found;
  }

  std::vector<OdometrySample> samples;
  uint64_t sent = 0;

 private:
  std::unique_ptr<scooter::drivers::CanBus> bus_;
  scooter::drivers::CanEncoder encoder_;
  scooter::drivers::CanReceiver receiver_;
};

// What the scooter did after the last command at t_last: when the brake bit first showed,
// when the travel stopped changing for good, and how far it went after t_last.
struct Stop {
  int64_t brake_ns = -1;  // after t_last
  int64_t standstill_ns = -1;
  double travel_after_m = 0.0;
};

Stop stop_after(const Client& c, int64_t t_last) {
  Stop s;
  const OdometrySample* before = c.at(t_last);
  double last_travel = before != nullptr ? before->odometry.travel_m : 0.0;
  int64_t last_change = t_last;
  for (const auto& x : c.samples) {
    if (x.t_ns <= t_last) continue;
    if (s.brake_ns < 0 && x.odometry.brake) s.brake_ns = x.t_ns - t_last;
    if (std::abs(x.odometry.travel_m - last_travel) > 1e-5) {
      last_travel = x.odometry.travel_m;
      last_change = x.t_ns;
    }
  }
  s.standstill_ns = last_change - t_last;
  if (before != nullptr && !c.samples.empty()) {
    s.travel_after_m = c.samples.back().odometry.travel_m - before->odometry.travel_m;
  }
  return s;
}

// min_brake_ns: the brake may not come sooner after the last command (the timeout is 100 ms);
// 0 after a kill, which may come up to a daemon period after the daemon's last command.
void check_stop(const Stop& s, const std::string& after, int64_t min_brake_ns) {
  const int64_t braking_ns = static_cast<int64_t>(kSpeed / kBrakeDecel * 1e9);
  check(s.brake_ns >= min_brake_ns && s.brake_ns <= kTimeoutNs + kMarginNs,
        "brake bit set " + ms(s.brake_ns) + " after " + after + " (ECU timeout 100 ms; " +
            "accepted " + ms(min_brake_ns) + ".." + ms(kTimeoutNs + kMarginNs) + ")");
  check(s.standstill_ns <= kTimeoutNs + braking_ns + kMarginNs,
        "travel stops growing " + ms(s.standstill_ns) + " after " + after + " (accepted up to " +
            ms(kTimeoutNs + braking_ns + kMarginNs) + ": timeout + v/1.5 m/s^2 + margin)");
  const double bound = kSpeed * 0.25 + kSpeed * kSpeed / (2 * kBrakeDecel) + 0.02;
  check(s.travel_after_m < bound, "travel after " + after + " " + std::to_string(s.travel_after_m) +
                                      " m (< " + std::to_string(bound) + " m)");
}

// Stereo pairs from the ring, as the daemon's shm camera takes them.
struct FrameCount {
  uint64_t frames = 0;
  double stddev = 0.0;
};

FrameCount count_frames(const std::string& name, int64_t duration_ns) {
  scooter::drivers::mock::ShmCameraOptions options;
  options.name = name;
  scooter::drivers::mock::ShmStereoCamera camera(options);
  std::string error;
  FrameCount count;
  if (!camera.start(&error)) {
    std::printf("shm camera: %s\n", error.c_str());
    return count;
  }
  scooter::drivers::StereoFrame frame;
  const int64_t end = monotonic_ns() + duration_ns;
  while (monotonic_ns() < end) {
    camera.service(monotonic_ns());
    if (camera.latest(frame)) {
      ++count.frames;
      cv::Scalar mean, stddev;
      cv::meanStdDev(frame.left, mean, stddev);
      count.stddev = stddev[0];
    }
    std::this_thread::sleep_for(5ms);
  }
  return count;
}

struct Paths {
  std::string dir, can, shm_name, sim_out, sim_err;
  std::string shm_file() const { return "/dev/shm/scooter-frames-" + shm_name; }
};

pid_t start_sim(const std::string& sim, const std::string& src, const Paths& p) {
  return spawn({sim, "--serve", "--world", src + "/sim/worlds/lab.toml", "--can", "unix:" + p.can,
                "--camera", "shm:" + p.shm_name},
               p.sim_out, p.sim_err);
}

unsigned long long summary_count(const std::string& text, const std::string& label) {
  const size_t at = text.find(" " + label);
  if (at == std::string::npos) return 0;
  size_t begin = text.rfind(' ', at - 1);
  begin = begin == std::string::npos ? 0 : begin + 1;
  return std::strtoull(text.substr(begin, at - begin).c_str(), nullptr, 10);
}

void stop_sim(pid_t sim, const Paths& p) {
  kill(sim, SIGTERM);
  const int code = wait_exit(sim, 15s);
  check(code == 0, "SIGTERM -> scooter-sim exits 0 (got " + std::to_string(code) + ")");
  check(!std::filesystem::exists(p.shm_file()), "scooter-sim removed its ring " + p.shm_file());
}

int drive_test(const std::string& canbus, const std::string& sim, const std::string& src,
               const Paths& p) {
  const pid_t broker = spawn({canbus, p.can}, p.dir + "/broker.out", p.dir + "/broker.err");
  check(broker > 0 && eventually([&] { return connectable(p.can, SOCK_SEQPACKET); }, 20s),
        "scooter-canbus listens");
  const pid_t pid = start_sim(sim, src, p);
  Client c(p.can);
  check(pid > 0 && eventually(
                       [&] {
                         c.poll();
                         return c.samples.size() > 10;
                       },
                       30s),
        "ODOMETRY arrives from scooter-sim --serve");
  c.run(500 * kMs, nullptr);
  const double travel0 = c.samples.empty() ? 0.0 : c.samples.back().odometry.travel_m;
  check(!c.samples.empty() && c.samples.back().odometry.brake &&
            !c.samples.back().odometry.drive_enabled,
        "without commands the ECU brakes and does not drive");

  // Frames the ECU must ignore, each an enabled 0.3 m/s command: 20 of each kind (1 s).
  int bad = 0;
  c.run(1000 * kMs, [&] {
    CanFrame f = c.drive(kSpeed, true);
    f.data[scooter::drivers::kCrcByte] ^= 0x5A;
    ++bad;
    return std::optional<CanFrame>(f);
  });
  c.run(1000 * kMs, [&] {
    CanFrame f = c.drive(kSpeed, true);
    f.dlc = 7;
    ++bad;
    return std::optional<CanFrame>(f);
  });
  const CanFrame accepted = c.drive(0.0, false);  // a valid frame; its counter is then repeated
  bool first = true;
  c.run(1050 * kMs, [&] {
    if (first) {
      first = false;
      return std::optional<CanFrame>(accepted);
    }
    CanFrame f = scooter::drivers::encode(DriveCommand{.speed_m_s = kSpeed, .enable = true},
                                          c.drive_id(), scooter::drivers::alive_counter(accepted));
    ++bad;
    return std::optional<CanFrame>(f);
  });
  c.run(300 * kMs, nullptr);
  bool enabled_seen = false;
  for (const auto& s : c.samples) enabled_seen = enabled_seen || s.odometry.drive_enabled;
  const double travel1 = c.samples.back().odometry.travel_m;
  check(std::abs(travel1 - travel0) < 1e-3 && !enabled_seen,
        std::to_string(bad) +
            " bad-CRC, bad-DLC and repeated-counter frames: the scooter does "
            "not move (travel " +
            std::to_string(travel1 - travel0) + " m)");

  // Valid commands at 20 Hz for 3 s: travel ~ v (T - v / 2a).
  const int64_t drive_ns = 3000 * kMs;
  const int64_t t0 = monotonic_ns();
  const int64_t t_last =
      c.run(drive_ns, [&] { return std::optional<CanFrame>(c.drive(kSpeed, true)); });
  const OdometrySample* end = c.at(t_last);
  const OdometrySample* begin = c.at(t0);
  const double travelled =
      end != nullptr && begin != nullptr ? end->odometry.travel_m - begin->odometry.travel_m : 0.0;
  const double expected =
      kSpeed * (1e-9 * static_cast<double>(t_last - t0) - kSpeed / (2 * kAccel));
  check(travelled > 0.6 * expected && travelled < 1.3 * expected,
        "3 s of 0.3 m/s commands: ODOMETRY travel " + std::to_string(travelled) + " m (about " +
            std::to_string(expected) + " m expected, accepted 60..130 %)");
  check(end != nullptr && end->odometry.drive_enabled && !end->odometry.brake,
        "... driving enabled, brake off while the commands come");

  // Stop sending: the ECU's own 100 ms timeout.
  c.run(1500 * kMs, nullptr);
  check_stop(stop_after(c, t_last), "the last command", 50 * kMs);

  const FrameCount frames = count_frames(p.shm_name, 2000 * kMs);
  check(frames.frames >= 15 && frames.stddev > 5.0,
        std::to_string(frames.frames) +
            " stereo pairs read from the ring in 2 s (20 fps; "
            "accepted >= 15), textured (stddev " +
            std::to_string(frames.stddev) + ")");

  stop_sim(pid, p);
  const std::string out = slurp(p.sim_out);
  check(summary_count(out, "rejected") >= static_cast<unsigned long long>(bad),
        "the sim's summary counts the rejected frames: " + out);
  check(connectable(p.can, SOCK_SEQPACKET), "the external broker's socket is left alone");
  kill(broker, SIGTERM);
  wait_exit(broker, 10s);
  if (failures() != 0) std::printf("--- scooter-sim stderr ---\n%s\n", slurp(p.sim_err).c_str());
  return 0;
}

int own_broker_test(const std::string& sim, const std::string& src, const Paths& p) {
  const pid_t pid = start_sim(sim, src, p);
  check(pid > 0 && eventually([&] { return connectable(p.can, SOCK_SEQPACKET); }, 30s),
        "scooter-sim --serve starts a broker when none listens");
  Client c(p.can);
  check(eventually(
            [&] {
              c.poll();
              return c.samples.size() > 10;
            },
            20s),
        "ODOMETRY arrives through its broker");
  check(std::filesystem::exists(p.shm_file()), "the ring exists while it serves");
  stop_sim(pid, p);
  check(!std::filesystem::exists(p.can), "scooter-sim removed the socket of its broker");
  if (failures() != 0) std::printf("--- scooter-sim stderr ---\n%s\n", slurp(p.sim_err).c_str());
  return 0;
}

// JSON lines on the control socket.
class Control {
 public:
  explicit Control(const std::string& path) {
    fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof(a.sun_path) - 1);
    ok_ = connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0;
  }
  ~Control() { close(fd_); }
  bool ok() const { return ok_; }
  std::optional<nlohmann::json> request(const nlohmann::json& j) {
    const std::string line = j.dump() + "\n";
    if (::send(fd_, line.data(), line.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(line.size())) {
      return std::nullopt;
    }
    const int64_t end = monotonic_ns() + 5000 * kMs;
    while (monotonic_ns() < end) {
      if (const size_t nl = buffer_.find('\n'); nl != std::string::npos) {
        auto reply = nlohmann::json::parse(buffer_.substr(0, nl), nullptr, false);
        buffer_.erase(0, nl + 1);
        return reply;
      }
      pollfd pfd{fd_, POLLIN, 0};
      if (::poll(&pfd, 1, 50) <= 0) continue;
      char chunk[4096];
      const ssize_t n = recv(fd_, chunk, sizeof(chunk), 0);
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<size_t>(n));
    }
    return std::nullopt;
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buffer_;
};

int scooterd_test(const std::string& canbus, const std::string& sim, const std::string& scooterd,
                  const std::string& src, const Paths& p) {
  const pid_t broker = spawn({canbus, p.can}, p.dir + "/broker.out", p.dir + "/broker.err");
  check(broker > 0 && eventually([&] { return connectable(p.can, SOCK_SEQPACKET); }, 20s),
        "scooter-canbus listens");
  const pid_t pid = start_sim(sim, src, p);
  const std::string control = p.dir + "/control.sock";
  const pid_t daemon =
      spawn({scooterd, "--config", src + "/config/hil.toml", "--set", "can.uri=unix:" + p.can,
             "--set", "camera.uri=shm:" + p.shm_name, "--set", "control.socket=" + control},
            p.dir + "/scooterd.out", p.dir + "/scooterd.err");
  check(pid > 0 && daemon > 0 && eventually([&] { return connectable(control, SOCK_STREAM); }, 30s),
        "scooterd serves its control socket");
  Control ctl(control);
  int id = 0;
  check(ctl.ok() && eventually(
                        [&] {
                          const auto r = ctl.request({{"id", ++id}, {"cmd", "status"}});
                          return r && r->is_object() && (*r)["status"]["mode"] == "IDLE";
                        },
                        30s),
        "scooterd reaches IDLE on the simulated scooter");

  // Teleop requests every 100 ms (the daemon's dead man is 300 ms), as scooterctl teleop.
  Client c(p.can);
  check(eventually(
            [&] {
              c.poll();
              return c.samples.size() > 10;
            },
            10s),
        "ODOMETRY on the bus");
  const int64_t t0 = monotonic_ns();
  int64_t next = t0;
  bool refused = false;
  while (monotonic_ns() < t0 + 3000 * kMs) {
    c.poll();
    if (monotonic_ns() >= next) {
      const auto r =
          ctl.request({{"id", ++id}, {"cmd", "teleop"}, {"speed", kSpeed}, {"steering_deg", 0.0}});
      refused = refused || !r || !(*r).value("ok", false);
      next += 100 * kMs;
    }
    std::this_thread::sleep_for(1ms);
  }
  const OdometrySample* begin = c.at(t0);
  const double travelled = begin != nullptr && !c.samples.empty()
                               ? c.samples.back().odometry.travel_m - begin->odometry.travel_m
                               : 0.0;
  check(!refused, "the daemon accepts the teleop requests");
  check(travelled > 0.3 && c.samples.back().odometry.drive_enabled,
        "teleop through scooterd drives the simulated scooter: " + std::to_string(travelled) +
            " m in 3 s at 0.3 m/s");

  const int64_t t_kill = monotonic_ns();
  kill(daemon, SIGKILL);
  c.run(1500 * kMs, nullptr);
  check_stop(stop_after(c, t_kill), "kill -9 of scooterd", 0);
  const int code = wait_exit(daemon, 5s);
  check(code == 128 + SIGKILL, "scooterd was killed (status " + std::to_string(code) + ")");

  stop_sim(pid, p);
  kill(broker, SIGTERM);
  wait_exit(broker, 10s);
  if (failures() != 0) {
    std::printf("--- scooter-sim stderr ---\n%s\n", slurp(p.sim_err).c_str());
    std::printf("--- scooterd stderr ---\n%s\n", slurp(p.dir + "/scooterd.err").c_str());
  }
  return 0;
}

// scooterd with the shm camera on a simulated teach run (partition world, the simulated person
// drives): the manual bit puts it in TEACH, the map grows from the stereo pairs of the ring,
// and the end of the run (the person lets go) returns it to IDLE with the map kept.
int teach_map_test(const std::string& canbus, const std::string& sim, const std::string& scooterd,
                   const std::string& src, const Paths& p) {
  const pid_t broker = spawn({canbus, p.can}, p.dir + "/broker.out", p.dir + "/broker.err");
  check(broker > 0 && eventually([&] { return connectable(p.can, SOCK_SEQPACKET); }, 20s),
        "scooter-canbus listens");
  const std::string control = p.dir + "/control.sock";
  const std::string state = p.dir + "/state";
  std::filesystem::create_directories(state);
  auto start_daemon = [&](const std::string& log) {
    return spawn({scooterd, "--config", src + "/config/hil.toml", "--set", "can.uri=unix:" + p.can,
                  "--set", "camera.uri=shm:" + p.shm_name, "--set", "control.socket=" + control,
                  "--set", "paths.state_dir=" + state,
                  // What is tested here is the camera and the map, not the 50 ms odometry
                  // check, which a rendering simulator on a busy 2-core machine can trip.
                  "--set", "safety.odometry_stale_ms=500", "--set", "safety.head_stale_ms=500"},
                 p.dir + "/" + log + ".out", p.dir + "/" + log + ".err");
  };
  // scooterd first: it must see the manual bit rise (IDLE -> TEACH) when the person starts.
  const pid_t daemon = start_daemon("scooterd");
  check(daemon > 0 && eventually([&] { return connectable(control, SOCK_STREAM); }, 30s),
        "scooterd with the shm camera serves its control socket (the ring is not there yet)");
  const pid_t pid = spawn({sim, "--serve", "--world", src + "/sim/worlds/partition.toml", "--can",
                           "unix:" + p.can, "--camera", "shm:" + p.shm_name, "--scenario", "teach"},
                          p.sim_out, p.sim_err);
  Control ctl(control);
  int id = 0;
  auto status = [&]() -> nlohmann::json {
    const auto r = ctl.request({{"id", ++id}, {"cmd", "status"}});
    return r && r->is_object() && r->contains("status") ? (*r)["status"] : nlohmann::json();
  };
  check(
      pid > 0 && ctl.ok() && eventually([&] { return status().value("mode", "") == "TEACH"; }, 30s),
      "the simulated person's manual bit puts scooterd in TEACH");
  uint64_t first = 0;
  uint64_t most = 0;
  uint64_t pairs = 0;
  bool idle_again = eventually(
      [&] {
        const nlohmann::json st = status();
        const uint64_t points = st.value("map_points", uint64_t{0});
        pairs = st.value("stereo_pairs", uint64_t{0});
        if (first == 0 && points > 0) first = points;
        most = std::max(most, points);
        return st.value("mode", "") == "IDLE" && points > 0;
      },
      60s);
  const nlohmann::json end = status();
  check(first > 0 && most > first, "the map grows in TEACH from the shm camera: first " +
                                       std::to_string(first) + " points, at most " +
                                       std::to_string(most) + ", " + std::to_string(pairs) +
                                       " stereo pairs");
  check(idle_again, "the end of the teach run (the person lets go) returns scooterd to IDLE with " +
                        std::to_string(end.value("map_points", uint64_t{0})) + " map points");

  // map save in IDLE: the control thread writes the loop's map to the state directory.
  const auto saved =
      ctl.request({{"id", ++id}, {"cmd", "map"}, {"action", "save"}, {"path", "taught.map"}});
  check(saved && saved->value("ok", false) && std::filesystem::exists(state + "/taught.map") &&
            (*saved)["points"] == end.value("map_points", uint64_t{0}),
        "map save taught.map writes the taught map to the state directory: " +
            (saved ? saved->dump() : std::string("no reply")));
  kill(daemon, SIGTERM);
  check(wait_exit(daemon, 10s) == 0, "scooterd exits 0 on SIGTERM");

  // A fresh scooterd loads it and accepts repeat on it.
  const pid_t fresh = start_daemon("scooterd-fresh");
  check(fresh > 0 && eventually([&] { return connectable(control, SOCK_STREAM); }, 30s),
        "a fresh scooterd serves its control socket");
  Control ctl2(control);
  auto status2 = [&]() -> nlohmann::json {
    const auto r = ctl2.request({{"id", ++id}, {"cmd", "status"}});
    return r && r->is_object() && r->contains("status") ? (*r)["status"] : nlohmann::json();
  };
  // On a busy machine a late ODOMETRY at start-up can latch an odometry-stale FAULT: the
  // operator's reset clears it once the frames come.
  int resets = 0;
  check(eventually(
            [&] {
              const std::string mode = status2().value("mode", "");
              if (mode == "FAULT") {
                ++resets;
                ctl2.request({{"id", ++id}, {"cmd", "reset"}});
              }
              return mode == "IDLE";
            },
            30s),
        "the fresh scooterd reaches IDLE (" + std::to_string(resets) + " resets)");
  check(!status2().value("repeat_ready", true), "the fresh scooterd has no map for repeat");
  const auto missing =
      ctl2.request({{"id", ++id}, {"cmd", "map"}, {"action", "load"}, {"path", "nothing.map"}});
  check(missing && !missing->value("ok", true) && (*missing)["error_kind"] == "failed" &&
            missing->value("error", "").find(state + "/nothing.map") != std::string::npos,
        "map load of a missing file is an error naming it: " +
            (missing ? missing->dump() : std::string("no reply")));
  const auto loaded =
      ctl2.request({{"id", ++id}, {"cmd", "map"}, {"action", "load"}, {"path", "taught.map"}});
  check(loaded && loaded->value("ok", false) && (*loaded)["points"] == (*saved)["points"],
        "map load taught.map: " + (loaded ? loaded->dump() : std::string("no reply")));
  check(eventually([&] { return status2().value("repeat_ready", false); }, 10s),
        "the loop takes the loaded map for repeat (status repeat_ready)");
  const auto repeat = ctl2.request({{"id", ++id}, {"cmd", "repeat"}});
  check(repeat && repeat->value("ok", false),
        "repeat is accepted on the loaded map: " + (repeat ? repeat->dump() : "no reply"));
  ctl2.request({{"id", ++id}, {"cmd", "stop"}});
  kill(fresh, SIGTERM);
  check(wait_exit(fresh, 10s) == 0, "the fresh scooterd exits 0 on SIGTERM");
  stop_sim(pid, p);
  kill(broker, SIGTERM);
  wait_exit(broker, 10s);
  if (failures() != 0) {
    std::printf("--- scooter-sim stderr ---\n%s\n", slurp(p.sim_err).c_str());
    std::printf("--- scooterd stderr ---\n%s\n", slurp(p.dir + "/scooterd.err").c_str());
    std::printf("--- fresh scooterd stderr ---\n%s\n",
                slurp(p.dir + "/scooterd-fresh.err").c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(
        stderr,
        "usage: %s drive|own-broker|scooterd|teach-map SCOOTER_CANBUS SCOOTER_SIM SCOOTERD "
        "SOURCE_DIR\n",
        argv[0]);
    return 2;
  }
  if (!std::filesystem::is_directory("/dev/shm")) {
    std::printf("SKIP: no /dev/shm for the frame ring\n");
    return 77;
  }
  const std::string mode = argv[1];
  char pattern[] = "/tmp/scooter-serve-hil-XXXXXX";
  if (mkdtemp(pattern) == nullptr) {
    std::perror("mkdtemp");
    return 1;
  }
  Paths p;
  p.dir = pattern;
  p.can = p.dir + "/can.sock";
  p.shm_name = "serve-hil-" + std::to_string(getpid());
  p.sim_out = p.dir + "/sim.out";
  p.sim_err = p.dir + "/sim.err";
  if (mode == "drive") {
    drive_test(argv[2], argv[3], argv[5], p);
  } else if (mode == "own-broker") {
    own_broker_test(argv[3], argv[5], p);
  } else if (mode == "scooterd") {
    scooterd_test(argv[2], argv[3], argv[4], argv[5], p);
  } else if (mode == "teach-map") {
    teach_map_test(argv[2], argv[3], argv[4], argv[5], p);
  } else {
    std::fprintf(stderr, "unknown mode '%s': expected drive, own-broker, scooterd or teach-map\n",
                 mode.c_str());
    return 2;
  }
  for (const pid_t pid : std::vector<pid_t>(g_children)) {
    std::printf("killing %d, still running at the end\n", static_cast<int>(pid));
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
  }
  std::filesystem::remove_all(p.dir);
  std::filesystem::remove(p.shm_file());
  std::printf("%s\n", failures() == 0 ? "PASS" : "FAIL");
  return failures() == 0 ? 0 : 1;
}
