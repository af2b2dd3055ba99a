// The daemon's side of the CAN protocol (DESIGN.md section 4): drains the bus each cycle
// (bounded), checks and decodes ODOMETRY and HEAD_STATE, tracks their freshness, and sends
// DRIVE_COMMAND and HEAD_COMMAND every cycle and HEARTBEAT at its rate. Allocation-free after
// construction; never blocks.
#pragma once

#include <array>
#include <cstdint>

#include "drivers/can_bus.hpp"
#include "drivers/can_protocol.hpp"

namespace scooter::app {

struct VehicleLinkOptions {
  drivers::CanIds ids;
  size_t max_frames_per_cycle = 64;
  int64_t heartbeat_period_ns = 100'000'000;  // 10 Hz
  int64_t odometry_stale_ns = 50'000'000;
  int64_t head_stale_ns = 100'000'000;
  double max_step_m = 0.5;  // larger travel between two frames is rejected
};

// One ODOMETRY frame's increment: the motion model's input (Moon et al. Eq. 1).
struct OdometryStep {
  double travel_m = 0.0;  // front-wheel travel since the previous frame (wrap-safe)
  double steering_rad = 0.0;
  int64_t timestamp_ns = 0;
};
inline constexpr size_t kMaxOdometrySteps = 64;

// What the vehicle told us, as of the last sense().
struct VehicleState {
  drivers::Odometry odometry;
  drivers::HeadState head;
  bool have_odometry = false;
  bool have_head = false;
  int64_t odometry_ns = 0;  // receive time of the newest accepted ODOMETRY
  int64_t head_ns = 0;
  double travel_since_last_sense_m = 0.0;  // wrap-safe, summed over this cycle's frames
  uint32_t odometry_frames = 0;            // accepted this cycle
  // This cycle's increments, oldest first (at most kMaxOdometrySteps; more are merged into
  // the last one so no travel is lost).
  std::array<OdometryStep, kMaxOdometrySteps> steps{};
  size_t step_count = 0;
  uint64_t jumps = 0;  // increments over max_step_m, rejected (an odometry fault)
};

class VehicleLink {
 public:
  VehicleLink(drivers::CanBus& bus, const VehicleLinkOptions& options);

  // Reads at most max_frames_per_cycle frames and updates state(). Call once per cycle.
  void sense(int64_t now_ns);
  const VehicleState& state() const { return state_; }

  bool odometry_stale(int64_t now_ns) const;
  // SIGHUP: new staleness limits (the loop's thread).
  void set_stale_limits(int64_t odometry_ns, int64_t head_ns) {
    options_.odometry_stale_ns = odometry_ns;
    options_.head_stale_ns = head_ns;
  }
  bool head_stale(int64_t now_ns) const;
  // Bus-off, disconnected, or the last write failed.
  bool bus_fault() const;

  // Sends this cycle's commands, and the heartbeat when it is due.
  void actuate(int64_t now_ns, const drivers::DriveCommand& drive, const drivers::HeadCommand& head,
               const drivers::Heartbeat& heartbeat);

  drivers::CanReceiverCounts counts() const { return receiver_.counts(); }
  drivers::CanStats bus_stats() const { return bus_.stats(); }
  drivers::BusState bus_state() const { return bus_.state(); }
  uint64_t write_failures() const { return write_failures_; }

 private:
  bool send(const drivers::CanFrame& frame, int64_t now_ns);

  drivers::CanBus& bus_;
  VehicleLinkOptions options_;
  drivers::CanReceiver receiver_;
  drivers::CanEncoder encoder_;
  std::array<drivers::CanFrame, 256> rx_{};
  VehicleState state_;
  int64_t next_heartbeat_ns_ = INT64_MIN;
  bool last_write_failed_ = false;
  uint64_t write_failures_ = 0;
};

}  // namespace scooter::app
