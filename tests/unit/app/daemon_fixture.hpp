// A daemon core on a virtual clock and the in-process CAN bus, with a minimal ECU and head on
// the other end that the test scripts: what it sends and what the daemon sent back.
#pragma once

#include <array>
#include <variant>
#include <vector>

#include "app/daemon.hpp"
#include "drivers/can_protocol.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "rt/clock.hpp"

namespace scooter::app::test {

inline constexpr int64_t kMs = 1'000'000;

inline DaemonOptions test_options() {
  DaemonOptions o;
  o.executive.period_ns = 50 * kMs;
  o.vehicle.odometry_stale_ns = 50 * kMs;
  o.vehicle.head_stale_ns = 100 * kMs;
  o.reloadable.odometry_stale_ns = 50 * kMs;
  o.reloadable.head_stale_ns = 100 * kMs;
  return o;
}

class DaemonFixture {
 public:
  explicit DaemonFixture(const DaemonOptions& options = test_options())
      : daemon_bus_(hub_.add_endpoint()),
        ecu_bus_(hub_.add_endpoint()),
        daemon_(options, DaemonBackends{&daemon_bus_, nullptr, nullptr}, clock_) {}

  // Runs n cycles; before each, the ECU sends odometry and head state when told to.
  void cycles(int n) {
    for (int i = 0; i < n; ++i) {
      if (ecu_alive) {
        drivers::Odometry odo;
        odo.travel_m = travel_m;
        odo.manual = manual;
        odo.ecu_fault = ecu_fault;
        ecu_bus_.write(stamp(encoder_(odo)));
      }
      if (head_alive) ecu_bus_.write(stamp(encoder_(drivers::HeadState{})));
      daemon_.step();
      collect();
    }
  }

  void collect() {
    std::array<drivers::CanFrame, 64> frames{};
    const size_t n = ecu_bus_.read(frames);
    for (size_t i = 0; i < n; ++i) {
      auto received = receiver_.receive(frames[i]);
      if (auto* d = std::get_if<drivers::DriveCommand>(&received.message)) drives.push_back(*d);
      if (auto* h = std::get_if<drivers::Heartbeat>(&received.message)) heartbeats.push_back(*h);
    }
  }

  drivers::CanFrame stamp(drivers::CanFrame f) const {
    f.timestamp_ns = clock_.now_ns();
    return f;
  }

  Daemon& daemon() { return daemon_; }
  rt::VirtualClock& clock() { return clock_; }
  drivers::CanLoopbackHub& hub() { return hub_; }
  drivers::CanBus& ecu_bus() { return ecu_bus_; }

  bool ecu_alive = true;
  bool head_alive = true;
  bool manual = false;
  bool ecu_fault = false;
  double travel_m = 0.0;
  std::vector<drivers::DriveCommand> drives;
  std::vector<drivers::Heartbeat> heartbeats;

 private:
  rt::VirtualClock clock_{1'000 * kMs};
  drivers::CanLoopbackHub hub_;
  drivers::CanLoopbackEndpoint& daemon_bus_;
  drivers::CanLoopbackEndpoint& ecu_bus_;
  drivers::CanEncoder encoder_;
  drivers::CanReceiver receiver_;
  Daemon daemon_;
};

}  // namespace scooter::app::test
