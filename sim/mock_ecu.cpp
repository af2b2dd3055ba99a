// The mock ECU and head (see mock_ecu.hpp).
#include "sim/mock_ecu.hpp"

#include <variant>

namespace scooter::sim {

const char* to_string(StreamFault fault) {
  switch (fault) {
    case StreamFault::kNone:
      return "none";
    case StreamFault::kOff:
      return "off";
    case StreamFault::kStuck:
      return "stuck";
    case StreamFault::kNoisy:
      return "noisy";
  }
  return "unknown";
}

MockEcu::MockEcu(Plant& plant, drivers::CanBus& bus, const MockEcuOptions& options)
    : plant_(plant),
      bus_(bus),
      options_(options),
      rng_(options.seed ^ 0xEC0ull),
      encoder_(options.ids),
      drive_checker_(options.ids.drive_command),
      head_checker_(options.ids.head_command) {}

void MockEcu::set_person_command(const PersonCommand& command, bool person_pans) {
  person_ = command;
  person_pans_ = person_pans;
}

void MockEcu::set_fault(Stream stream, StreamFault fault) {
  faults_[static_cast<size_t>(stream)] = fault;
}

void MockEcu::receive(int64_t now_ns) {
  for (;;) {
    const size_t n = bus_.read(rx_);
    for (size_t i = 0; i < n; ++i) {
      const drivers::CanFrame& f = rx_[i];
      if (f.id == options_.ids.drive_command) {
        if (drive_checker_.check(f) != drivers::RxVerdict::kAccepted) {
          ++counts_.rejected;
          continue;
        }
        last_drive_ = drivers::decode_drive_command(f);
        last_drive_ns_ = now_ns;
        ++counts_.drive_commands;
      } else if (f.id == options_.ids.head_command) {
        if (head_checker_.check(f) != drivers::RxVerdict::kAccepted) {
          ++counts_.rejected;
          continue;
        }
        const drivers::HeadCommand h = drivers::decode_head_command(f);
        if (!manual_ || !person_pans_) plant_.command_head(h.target_pan_rad, h.max_rate_rad_s);
        ++counts_.head_commands;
      }
    }
    if (n < rx_.size()) break;
  }

  if (manual_) {
    plant_.command_drive(person_.speed_mps, person_.steer_rad, person_.brake);
    if (person_pans_) plant_.command_head(person_.pan_target_rad, person_.pan_rate_rad_s);
    drive_enabled_ = false;
    return;
  }
  // Drive only on a valid command with enable=1 from the last 100 ms; otherwise ramp to zero
  // and brake (the plant's brake deceleration is the ramp).
  const bool fresh = now_ns - last_drive_ns_ <= options_.command_timeout_ns;
  if (!fresh && !timed_out_) ++counts_.timeouts;
  timed_out_ = !fresh;
  drive_enabled_ = fresh && last_drive_.enable && !last_drive_.brake && !ecu_fault_;
  if (drive_enabled_) {
    plant_.command_drive(last_drive_.speed_m_s, last_drive_.steering_rad, false);
  } else {
    plant_.command_drive(0.0, plant_.steer(), true);
  }
}

void MockEcu::publish(int64_t now_ns) {
  if (now_ns < next_publish_ns_) return;
  next_publish_ns_ =
      (next_publish_ns_ == INT64_MIN ? now_ns : next_publish_ns_) + options_.publish_period_ns;
  if (next_publish_ns_ <= now_ns) next_publish_ns_ = now_ns + options_.publish_period_ns;

  drivers::Odometry odo;
  odo.travel_m = plant_.odometry().travel_m;
  odo.steering_rad = plant_.odometry().steer_rad;
  odo.manual = manual_;
  odo.drive_enabled = drive_enabled_;
  odo.brake = !drive_enabled_ && !manual_;
  odo.ecu_fault = ecu_fault_;
  drivers::HeadState head;
  head.pan_rad = plant_.head().pan_rad;
  head.pan_rate_rad_s = plant_.head().rate_rad_s;
  head.moving = plant_.head().moving;
  head.at_limit = plant_.head().at_limit;

  switch (faults_[static_cast<size_t>(Stream::kOdometry)]) {
    case StreamFault::kNone:
      stuck_odometry_ = odo;
      break;
    case StreamFault::kOff:
      odo = {};
      break;
    case StreamFault::kStuck:
      odo = stuck_odometry_;
      break;
    case StreamFault::kNoisy:
      odo.travel_m += options_.noisy_travel_sigma_m * rng_.normal();
      odo.steering_rad += options_.noisy_angle_sigma_rad * rng_.normal();
      stuck_odometry_ = odo;
      break;
  }
  switch (faults_[static_cast<size_t>(Stream::kHeadState)]) {
    case StreamFault::kNone:
      stuck_head_ = head;
      break;
    case StreamFault::kOff:
      head = {};
      break;
    case StreamFault::kStuck:
      head = stuck_head_;
      break;
    case StreamFault::kNoisy:
      head.pan_rad += options_.noisy_angle_sigma_rad * rng_.normal();
      stuck_head_ = head;
      break;
  }
  const auto stamp = [now_ns](drivers::CanFrame f) {
    f.timestamp_ns = now_ns;
    return f;
  };
  if (faults_[static_cast<size_t>(Stream::kOdometry)] != StreamFault::kOff) {
    bus_.write(stamp(encoder_(odo)));
    ++counts_.published;
  }
  if (faults_[static_cast<size_t>(Stream::kHeadState)] != StreamFault::kOff) {
    bus_.write(stamp(encoder_(head)));
    ++counts_.published;
  }
}

}  // namespace scooter::sim
