// One side of the two-process mock CAN bus test: "ecu" publishes ODOMETRY and answers each
// DRIVE_COMMAND; "daemon" sends commands one at a time and checks every answer.
// Both go through open_can_bus("unix:PATH"), the codec and the receive checks.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/can_protocol.hpp"

namespace {

using namespace scooter::drivers;

constexpr double kTravelPerCommandM = 0.001;
constexpr int64_t kSecond = 1'000'000'000;

int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * kSecond + ts.tv_nsec;
}

void nap() {
  std::this_thread::sleep_for(std::chrono::microseconds(200));
}

bool wait_connected(CanBus& bus) {
  const int64_t end = now_ns() + 20 * kSecond;
  while (bus.state() != BusState::kOk && now_ns() < end) {
    bus.service(now_ns());
    nap();
  }
  return bus.state() == BusState::kOk;
}

// Publishes ODOMETRY every 10 ms like a real ECU, and at once after each DRIVE_COMMAND:
// travel counts the commands received, steering and drive-enabled echo the last one.
int run_ecu(CanBus& bus) {
  CanEncoder encoder;
  CanReceiver receiver;
  std::vector<CanFrame> frames(32);
  Odometry odometry;
  int commands = 0;
  int64_t next_publish = 0;
  const int64_t end = now_ns() + 120 * kSecond;
  while (now_ns() < end) {
    bus.service(now_ns());
    const size_t n = bus.read(frames);
    bool publish = now_ns() >= next_publish;
    for (size_t i = 0; i < n; ++i) {
      const ReceivedMessage m = receiver.receive(frames[i]);
      if (const auto* command = std::get_if<DriveCommand>(&m.message)) {
        ++commands;
        odometry.travel_m = commands * kTravelPerCommandM;
        odometry.steering_rad = command->steering_rad;
        odometry.drive_enabled = command->enable;
        publish = true;
      } else if (const auto* beat = std::get_if<Heartbeat>(&m.message)) {
        if (beat->mode == HeartbeatMode::kEstop) {
          std::printf("ecu: %d commands, %llu lost, %llu rejected frames\n", commands,
                      static_cast<unsigned long long>(receiver.counts().drive_command.lost),
                      static_cast<unsigned long long>(receiver.counts().rejected()));
          return receiver.counts().rejected() == 0 ? 0 : 1;
        }
      }
    }
    if (publish) {
      // A frame the queue refused is retried as is: re-encoding would skip a counter.
      const CanFrame frame = encoder(odometry);
      while (!bus.write(frame)) nap();
      next_publish = now_ns() + 10'000'000;
    }
    if (n == 0) nap();
  }
  std::fprintf(stderr, "ecu: no stop heartbeat within 120 s\n");
  return 1;
}

// Waits for ODOMETRY frames until one satisfies `done`; every frame must pass `valid`.
template <typename Done, typename Valid>
bool await_odometry(CanBus& bus, CanReceiver& receiver, Done done, Valid valid) {
  std::vector<CanFrame> frames(32);
  const int64_t end = now_ns() + 20 * kSecond;
  bool finished = false;
  while (now_ns() < end) {
    const size_t n = bus.read(frames);
    for (size_t i = 0; i < n; ++i) {
      const ReceivedMessage m = receiver.receive(frames[i]);
      const auto* odometry = std::get_if<Odometry>(&m.message);
      if (odometry == nullptr) continue;
      if (!valid(*odometry)) return false;
      finished = finished || done(*odometry);
    }
    if (finished) return true;  // after the whole batch: every frame goes through the checks
    if (n == 0) nap();
  }
  std::fprintf(stderr, "daemon: no expected ODOMETRY within 20 s\n");
  return false;
}

// Sends DRIVE_COMMANDs one at a time; each must come back as ODOMETRY whose travel has
// advanced by exactly one step and which echoes the command.
int run_daemon(CanBus& bus, int count) {
  CanEncoder encoder;
  CanReceiver receiver;
  // The ECU is there once it publishes; only then do commands have a listener.
  if (!await_odometry(
          bus, receiver, [](const Odometry&) { return true; },
          [](const Odometry&) { return true; })) {
    return 1;
  }
  for (int k = 1; k <= count; ++k) {
    DriveCommand command;
    command.speed_m_s = 0.5;
    command.steering_rad = (k % 100) * 0.001;
    command.enable = (k % 2) == 0;
    const CanFrame frame = encoder(command);
    while (!bus.write(frame)) {
      bus.service(now_ns());
      nap();
    }
    const double before_m = (k - 1) * kTravelPerCommandM;
    const double after_m = k * kTravelPerCommandM;
    auto valid = [&](const Odometry& o) {
      const bool ok = std::abs(o.travel_m - before_m) < 1e-6 ||
                      (std::abs(o.travel_m - after_m) < 1e-6 &&
                       std::abs(o.steering_rad - command.steering_rad) < 1e-4 &&
                       o.drive_enabled == command.enable);
      if (!ok) {
        std::fprintf(stderr, "daemon: command %d: unexpected travel %.4f steering %.5f\n", k,
                     o.travel_m, o.steering_rad);
      }
      return ok;
    };
    auto answered = [&](const Odometry& o) { return std::abs(o.travel_m - after_m) < 1e-6; };
    if (!await_odometry(bus, receiver, answered, valid)) return 1;
  }
  Heartbeat stop;
  stop.mode = HeartbeatMode::kEstop;
  const CanFrame stop_frame = encoder(stop);
  while (!bus.write(stop_frame)) nap();
  const CanReceiverCounts c = receiver.counts();
  std::printf("daemon: %d round trips, %llu odometry frames, %llu lost, %llu rejected\n", count,
              static_cast<unsigned long long>(c.odometry.accepted),
              static_cast<unsigned long long>(c.odometry.lost),
              static_cast<unsigned long long>(c.rejected()));
  return c.rejected() == 0 && c.odometry.lost == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s ecu|daemon SOCKET [COUNT]\n", argv[0]);
    return 2;
  }
  const std::string role = argv[1];
  try {
    auto bus = open_can_bus(std::string("unix:") + argv[2]);
    if (!wait_connected(*bus)) {
      std::fprintf(stderr, "%s: no broker at %s within 20 s\n", role.c_str(), argv[2]);
      return 1;
    }
    if (role == "ecu") return run_ecu(*bus);
    if (role == "daemon") return run_daemon(*bus, argc > 3 ? std::atoi(argv[3]) : 200);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", role.c_str(), e.what());
    return 1;
  }
  std::fprintf(stderr, "unknown role '%s': expected ecu or daemon\n", role.c_str());
  return 2;
}
