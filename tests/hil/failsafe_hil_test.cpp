// Failsafes of issue 8 in separate processes: scooter-canbus, scooterd (config/hil.toml) with
// the mock GPIO shared with this program, and this program as the ECU and as a rogue client.
//  - a rogue client floods the bus with bad CRC, bad DLC and replayed (repeated-counter)
//    frames: all counted, the mode unchanged, the period kept;
//  - the e-stop asserted on the mock GPIO: a braking DRIVE_COMMAND in the same or the next
//    cycle, ESTOP latched until the input is released and a reset;
//  - the broker killed: CAN fault and FAULT within a few cycles; the broker back and a reset:
//    IDLE again.
// Usage: failsafe_hil_test SCOOTERD SCOOTER_CANBUS HIL_TOML
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "drivers/gpio_lines.hpp"
#include "drivers/mock/gpio_mock.hpp"
#include "tests/hil/hil_support.hpp"

namespace {

using namespace scooter::hil;
namespace drivers = scooter::drivers;

bool has_health(const json& status, const std::string& name) {
  if (!status.contains("health") || !status["health"].is_array()) return false;
  for (const json& h : status["health"]) {
    if (h.is_string() && h.get<std::string>() == name) return true;
  }
  return false;
}

uint64_t counter(const json& stats, const char* stream, const char* key) {
  return stats["can"][stream].value(key, uint64_t{0});
}

// Floods the bus for `duration` at about `rate_hz` frames a second: a third bad CRC, a third
// bad DLC, a third replays of the ECU's own last ODOMETRY frame (a repeated alive counter).
struct FloodResult {
  uint64_t bad_crc = 0, bad_dlc = 0, replayed = 0;
  uint64_t total() const { return bad_crc + bad_dlc + replayed; }
};

FloodResult flood(const std::string& can_path, std::chrono::milliseconds duration, double rate_hz) {
  auto bus = drivers::open_can_bus("unix:" + can_path);
  drivers::CanEncoder encoder;
  std::vector<drivers::CanFrame> rx(256);
  FloodResult sent;
  std::optional<drivers::CanFrame> last_ecu;
  const auto end = std::chrono::steady_clock::now() + duration;
  const auto step = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / rate_hz));
  auto next = std::chrono::steady_clock::now();
  for (uint64_t i = 0; std::chrono::steady_clock::now() < end; ++i) {
    bus->service(monotonic_ns());
    const size_t n = bus->read(rx);
    for (size_t k = 0; k < n; ++k) {
      if (rx[k].id == encoder.ids().odometry) last_ecu = rx[k];
    }
    drivers::CanFrame f = encoder(drivers::Odometry{});
    switch (i % 3) {
      case 0:
        f.data[1] ^= 0x5a;  // the CRC no longer matches
        if (bus->write(f)) ++sent.bad_crc;
        break;
      case 1:
        f.dlc = static_cast<uint8_t>(f.dlc - 1);
        if (bus->write(f)) ++sent.bad_dlc;
        break;
      default:
        if (last_ecu && bus->write(*last_ecu)) ++sent.replayed;
        break;
    }
    next += step;
    std::this_thread::sleep_until(next);
  }
  bus->service(monotonic_ns());
  return sent;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s SCOOTERD SCOOTER_CANBUS HIL_TOML\n", argv[0]);
    return 2;
  }
  const std::string dir = make_temp_dir("failsafe-hil");
  const std::string can_path = dir + "/can.sock";
  const std::string gpio_name = "failsafe-hil-" + std::to_string(getpid());
  Control control(dir + "/control.sock");

  pid_t broker = spawn({argv[2], can_path}, dir + "/broker.out", dir + "/broker.err");
  check(broker > 0 && eventually([&] { return connectable(can_path, SOCK_SEQPACKET); }, 20s),
        "scooter-canbus listens");
  auto panel = drivers::mock::MockGpioPanel::attach(gpio_name);
  auto ecu = std::make_unique<FakeEcu>(can_path);
  const pid_t daemon = spawn(
      {argv[1], "--config", argv[3], "--set", "can.uri=unix:" + can_path, "--set",
       "control.socket=" + control.socket(), "--set", "gpio.backend=mock:" + gpio_name, "--set",
       "gpio.debounce_ms=0", "--set", "camera.uri=none", "--set", "safety.odometry_stale_ms=500"},
      dir + "/scooterd.out", dir + "/scooterd.err");
  check(daemon > 0 && eventually([&] { return connectable(control.socket(), SOCK_STREAM); }, 30s),
        "scooterd serves its control socket");
  check(eventually([&] { return control.mode() == "IDLE"; }, 30s),
        "scooterd reaches IDLE with the ECU");

  // 1. A rogue client floods the bus.
  {
    const auto before = control.stats();
    const uint64_t ecu_before = ecu->odometry_sent();
    const auto t0 = std::chrono::steady_clock::now();
    std::atomic<bool> flooding{true};
    std::atomic<bool> left_idle{false};
    std::thread watcher([&] {
      while (flooding) {
        if (control.mode() != "IDLE") left_idle = true;
        std::this_thread::sleep_for(100ms);
      }
    });
    const FloodResult sent = flood(can_path, 3s, 600.0);
    flooding = false;
    watcher.join();
    std::this_thread::sleep_for(300ms);  // the last frames reach the daemon
    const auto after = control.stats();
    const uint64_t ecu_sent = ecu->odometry_sent() - ecu_before;
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    check(before && after, "stats before and after the flood");
    if (before && after) {
      const uint64_t crc =
          counter(*after, "odometry", "bad_crc") - counter(*before, "odometry", "bad_crc");
      const uint64_t dlc =
          counter(*after, "odometry", "wrong_dlc") - counter(*before, "odometry", "wrong_dlc");
      const uint64_t repeated = counter(*after, "odometry", "repeated_counter") -
                                counter(*before, "odometry", "repeated_counter");
      const uint64_t dropped = (*after)["can"].value("rx_dropped", uint64_t{0}) -
                               (*before)["can"].value("rx_dropped", uint64_t{0});
      const uint64_t accepted =
          counter(*after, "odometry", "accepted") - counter(*before, "odometry", "accepted");
      std::printf(
          "flood: sent %llu bad CRC, %llu bad DLC, %llu replayed; daemon counted %llu, "
          "%llu, %llu (dropped %llu); accepted %llu ODOMETRY in %.2f s\n",
          static_cast<unsigned long long>(sent.bad_crc),
          static_cast<unsigned long long>(sent.bad_dlc),
          static_cast<unsigned long long>(sent.replayed), static_cast<unsigned long long>(crc),
          static_cast<unsigned long long>(dlc), static_cast<unsigned long long>(repeated),
          static_cast<unsigned long long>(dropped), static_cast<unsigned long long>(accepted),
          wall_s);
      check(sent.total() > 1000, "the rogue sent over 1000 frames");
      check(crc + dropped >= sent.bad_crc && dlc + dropped >= sent.bad_dlc,
            "every bad CRC and bad DLC frame is counted (or counted as dropped)");
      // DESIGN.md section 4: a counter that repeats is refused, one that skips is accepted as
      // loss. A replay is refused when it follows the ECU's original; when the ECU's next
      // frame wins the race through the broker, the replay is a skip of 15 and accepted (a
      // 4-bit alive counter cannot tell the two apart). Most must be refused, and every frame
      // must be accounted for: each ECU frame and each replay is accepted or refused once.
      check(repeated + dropped >= sent.replayed * 8 / 10,
            "replayed frames are refused as repeated counters");
      const double accounted = static_cast<double>(accepted + repeated + dropped);
      const double expected = static_cast<double>(ecu_sent + sent.replayed);
      std::printf("flood: ECU sent %llu ODOMETRY; accepted + repeated + dropped = %.0f of %.0f\n",
                  static_cast<unsigned long long>(ecu_sent), accounted, expected);
      check(std::abs(accounted - expected) <= 10.0,
            "every ODOMETRY frame, the ECU's and the replays, is accepted or refused once");
      const double period_s = (*after)["period_ms"].get<double>() * 1e-3;
      const double cycles = static_cast<double>((*after)["cycles"].get<uint64_t>() -
                                                (*before)["cycles"].get<uint64_t>());
      std::printf("flood: %.0f cycles in %.2f s (%.0f expected at the period)\n", cycles, wall_s,
                  wall_s / period_s);
      check(cycles >= 0.8 * wall_s / period_s, "the loop kept its period under the flood");
    }
    check(!left_idle && control.mode() == "IDLE", "the mode stayed IDLE during the flood");
  }

  // 2. The e-stop, while teleop drives.
  {
    std::atomic<bool> driving{true};
    std::thread teleop([&] {
      Raw raw(control.socket());
      while (driving) {
        raw.request({{"cmd", "teleop"}, {"speed", 0.2}, {"steering_deg", 0}}, 1s);
        std::this_thread::sleep_for(100ms);
      }
    });
    check(eventually([&] { return ecu->last_drive_enabled(); }, 10s),
          "teleop drives: the ECU receives enabled drive commands");
    const int64_t asserted_ns = monotonic_ns();
    panel.set_input(drivers::GpioLine::kEstop, true);
    check(eventually([&] { return ecu->drive_commands_since(asserted_ns).size() >= 5; }, 5s),
          "drive commands keep coming after the e-stop");
    const auto since = ecu->drive_commands_since(asserted_ns);
    size_t first_brake = since.size();
    for (size_t i = 0; i < since.size(); ++i) {
      if (since[i].command.brake && !since[i].command.enable) {
        first_brake = i;
        break;
      }
    }
    std::printf("e-stop: the %zu. drive command after the edge brakes (%.1f ms after it)\n",
                first_brake + 1,
                first_brake < since.size()
                    ? static_cast<double>(since[first_brake].t_ns - asserted_ns) * 1e-6
                    : -1.0);
    // The command in flight when the line changed, then the same or the next cycle's.
    check(first_brake <= 2, "brake in the same or the next cycle after the e-stop");
    bool held = true;
    for (size_t i = first_brake; i < since.size(); ++i) {
      held = held && since[i].command.brake && !since[i].command.enable;
    }
    check(held, "every later drive command brakes");
    check(eventually([&] { return control.mode() == "ESTOP"; }, 5s), "the mode is ESTOP");
    driving = false;
    teleop.join();
    Raw raw(control.socket());
    auto reply = raw.request({{"id", 7}, {"cmd", "reset"}});
    check(reply && (*reply)["ok"] == false, "reset while the e-stop is held is refused");
    check(control.mode() == "ESTOP", "... and ESTOP stays latched");
    panel.set_input(drivers::GpioLine::kEstop, false);
    std::this_thread::sleep_for(300ms);
    check(control.mode() == "ESTOP", "releasing the e-stop alone does not leave ESTOP");
    check(eventually(
              [&] {
                Raw r(control.socket());
                auto a = r.request({{"id", 8}, {"cmd", "reset"}});
                return a && (*a)["ok"] == true;
              },
              10s),
          "released e-stop -> reset accepted");
    check(eventually([&] { return control.mode() == "IDLE"; }, 10s), "... and IDLE again");
  }

  // 3. The broker dies and comes back.
  {
    const auto before = control.status();
    const uint64_t cycles_before = before ? (*before)["cycles"].get<uint64_t>() : 0;
    kill(broker, SIGKILL);
    wait_exit(broker, 5s);
    std::optional<json> fault;
    eventually(
        [&] {
          auto s = control.status();
          if (s && (*s)["mode"] == "FAULT") fault = s;
          return fault.has_value();
        },
        10s, 5ms);
    check(fault.has_value(), "broker killed -> FAULT");
    if (fault) {
      const uint64_t cycles = (*fault)["cycles"].get<uint64_t>() - cycles_before;
      std::printf("broker killed: FAULT seen %llu cycles later, can_state %s, cause %s\n",
                  static_cast<unsigned long long>(cycles),
                  (*fault).value("can_state", std::string("?")).c_str(),
                  (*fault)["cause"].dump().c_str());
      check(has_health(*fault, "CAN fault"), "... with the health flag 'CAN fault'");
      check((*fault).value("can_state", std::string()) == "disconnected",
            "... and the CAN state 'disconnected'");
      // Two cycles, plus what this test's polling may lag on a loaded machine.
      check(cycles <= 6, "... within 2 cycles (+ polling slack)");
    }
    Raw raw(control.socket());
    auto reply = raw.request({{"id", 9}, {"cmd", "reset"}});
    check(reply && (*reply)["ok"] == false, "reset while the bus is gone is refused");
    broker = spawn({argv[2], can_path}, dir + "/broker2.out", dir + "/broker2.err");
    check(broker > 0 && eventually([&] { return connectable(can_path, SOCK_SEQPACKET); }, 20s),
          "the broker is back");
    check(eventually(
              [&] {
                Raw r(control.socket());
                auto a = r.request({{"id", 10}, {"cmd", "reset"}});
                return a && (*a)["ok"] == true;
              },
              20s, 200ms),
          "scooterd and the ECU reconnect -> reset accepted");
    check(eventually([&] { return control.mode() == "IDLE"; }, 10s), "... and IDLE again");
  }

  kill(daemon, SIGTERM);
  const int daemon_exit = wait_exit(daemon, 20s);
  check(daemon_exit == 0, "SIGTERM -> scooterd exits 0 (got " + std::to_string(daemon_exit) + ")");
  ecu.reset();
  kill(broker, SIGTERM);
  wait_exit(broker, 20s);
  drivers::mock::MockGpioLines::remove_shared(gpio_name);
  if (failures() != 0) {
    std::printf("--- scooterd stderr ---\n%s\n", slurp(dir + "/scooterd.err").c_str());
  }
  std::filesystem::remove_all(dir);
  std::printf("%s\n", failures() == 0 ? "PASS" : "FAIL");
  return failures() == 0 ? 0 : 1;
}
