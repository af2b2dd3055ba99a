// The safety policy table and the flag names (see health.hpp).
#include "app/health.hpp"

namespace scooter::app {

std::string_view to_string(Health health) {
  switch (health) {
    case Health::kOdometryStale:
      return "odometry stale";
    case Health::kHeadStale:
      return "head state stale";
    case Health::kCanFault:
      return "CAN fault";
    case Health::kCameraStale:
      return "camera stale";
    case Health::kLocalization:
      return "localization uncertain";
    case Health::kCrossTrack:
      return "cross-track error";
    case Health::kDeadlineMisses:
      return "deadline misses";
    case Health::kNoPath:
      return "no path";
    case Health::kEcuFault:
      return "ECU fault";
    case Health::kEncoderJump:
      return "odometry jump";
  }
  return "unknown";
}

std::string_view to_string(Action action) {
  switch (action) {
    case Action::kNone:
      return "none";
    case Action::kWarn:
      return "warn";
    case Action::kSlow:
      return "slow";
    case Action::kStop:
      return "stop";
    case Action::kBrakeAndLatch:
      return "brake-and-latch";
  }
  return "unknown";
}

std::string_view to_string(Mode mode) {
  switch (mode) {
    case Mode::kBoot:
      return "BOOT";
    case Mode::kIdle:
      return "IDLE";
    case Mode::kTeach:
      return "TEACH";
    case Mode::kRepeat:
      return "REPEAT";
    case Mode::kExplore:
      return "EXPLORE";
    case Mode::kFault:
      return "FAULT";
    case Mode::kEstop:
      return "ESTOP";
  }
  return "UNKNOWN";
}

bool HealthFlags::set(Health health, bool raised) {
  const uint32_t bit = 1u << static_cast<int>(health);
  const uint32_t before = bits_;
  bits_ = raised ? (bits_ | bit) : (bits_ & ~bit);
  return bits_ != before;
}

Action action_for(Health health, Mode mode) {
  const bool driving = is_autonomous(mode);
  switch (health) {
    // Losing the vehicle's own state or the bus is a fault in any mode: we can neither
    // command safely nor know what the vehicle does.
    case Health::kOdometryStale:
    case Health::kCanFault:
    case Health::kEcuFault:
    case Health::kEncoderJump:
      return mode == Mode::kBoot ? Action::kWarn : Action::kBrakeAndLatch;
    case Health::kHeadStale:
      return driving ? Action::kStop : Action::kWarn;
    // Without images the scooter keeps driving on odometry at reduced speed; the
    // localization check stops it once the covariance has grown past its limit.
    case Health::kCameraStale:
      return driving ? Action::kSlow : Action::kWarn;
    case Health::kLocalization:
    case Health::kCrossTrack:
    case Health::kNoPath:
      return driving ? Action::kBrakeAndLatch : Action::kWarn;
    case Health::kDeadlineMisses:
      return driving ? Action::kBrakeAndLatch : Action::kWarn;
  }
  return Action::kBrakeAndLatch;
}

PolicyDecision decide(const HealthFlags& flags, Mode mode) {
  PolicyDecision decision;
  for (int i = 0; i < kHealthCount; ++i) {
    const auto health = static_cast<Health>(i);
    if (!flags.raised(health)) continue;
    const Action action = action_for(health, mode);
    if (action > decision.action) decision = {action, health};
  }
  return decision;
}

}  // namespace scooter::app
