// Mode transitions (see mode_machine.hpp).
#include "app/mode_machine.hpp"

namespace scooter::app {
namespace {

constexpr Transition kOk{true, {}};
constexpr Transition refuse(std::string_view reason) {
  return {false, reason};
}

}  // namespace

Transition ModeMachine::booted() {
  if (mode_ != Mode::kBoot) return refuse("not booting");
  mode_ = Mode::kIdle;
  return kOk;
}

Transition ModeMachine::teach_start() {
  if (mode_ == Mode::kTeach) return refuse("already teaching");
  if (mode_ != Mode::kIdle) return refuse("teach starts only from IDLE");
  mode_ = Mode::kTeach;
  return kOk;
}

Transition ModeMachine::teach_stop() {
  if (mode_ != Mode::kTeach) return refuse("not teaching");
  mode_ = Mode::kIdle;
  return kOk;
}

Transition ModeMachine::arm(Mode target, const ArmingState& arming) {
  if (mode_ != Mode::kIdle) return refuse("autonomous driving starts only from IDLE");
  if (!estop_released_since_stop_) return refuse("e-stop not released since the last stop");
  if (!arming.config_valid) return refuse("configuration not valid");
  if (!arming.sensors_healthy) return refuse("sensors not healthy");
  if (target == Mode::kRepeat && !arming.map_valid) return refuse("no valid map loaded");
  mode_ = target;
  return kOk;
}

Transition ModeMachine::repeat_start(const ArmingState& arming) {
  return arm(Mode::kRepeat, arming);
}

Transition ModeMachine::explore_start(const ArmingState& arming) {
  return arm(Mode::kExplore, arming);
}

Transition ModeMachine::arrived() {
  if (!is_autonomous(mode_)) return refuse("not driving autonomously");
  mode_ = Mode::kIdle;
  return kOk;
}

Transition ModeMachine::missed_goal() {
  return arrived();  // the same way back to IDLE; the daemon tells the two apart
}

Transition ModeMachine::stop() {
  if (mode_ == Mode::kTeach || is_autonomous(mode_)) {
    mode_ = Mode::kIdle;
    return kOk;
  }
  if (mode_ == Mode::kIdle) return kOk;  // already stopped
  return refuse("FAULT and ESTOP need a reset");
}

Transition ModeMachine::reset(const HealthFlags& flags, bool estop_active) {
  if (mode_ != Mode::kFault && mode_ != Mode::kEstop) return refuse("nothing to reset");
  if (estop_active) return refuse("e-stop still asserted");
  const PolicyDecision decision = decide(flags, Mode::kIdle);
  if (decision.action == Action::kBrakeAndLatch) return refuse(to_string(decision.cause));
  mode_ = Mode::kIdle;
  return kOk;
}

void ModeMachine::estop(bool active) {
  if (active && !estop_active_) {
    mode_ = Mode::kEstop;
    estop_released_since_stop_ = false;
  }
  if (!active && estop_active_) estop_released_since_stop_ = true;
  estop_active_ = active;
}

void ModeMachine::latch_fault(Health cause) {
  if (mode_ == Mode::kEstop || mode_ == Mode::kFault) return;  // already latched
  fault_cause_ = cause;
  mode_ = Mode::kFault;
}

}  // namespace scooter::app
