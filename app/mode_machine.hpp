// The mode state machine of DESIGN.md section 10:
//   BOOT -> IDLE; IDLE <-> TEACH; IDLE -> REPEAT -> IDLE; IDLE -> EXPLORE -> IDLE;
//   any -> FAULT or ESTOP, both latched until a reset (and, for ESTOP, the input released).
// Requests are answered with a reason when refused; nothing here allocates.
#pragma once

#include <string_view>

#include "app/health.hpp"

namespace scooter::app {

// What autonomous driving needs before it is armed (DESIGN.md section 10).
struct ArmingState {
  bool sensors_healthy = false;
  bool map_valid = false;
  bool config_valid = true;
};

struct Transition {
  bool accepted = false;
  std::string_view reason;  // why it was refused (static text), empty when accepted
};

class ModeMachine {
 public:
  Mode mode() const { return mode_; }
  // The fault that latched FAULT (meaningful in FAULT).
  Health fault_cause() const { return fault_cause_; }

  // Start-up finished: BOOT -> IDLE.
  Transition booted();
  Transition teach_start();
  Transition teach_stop();
  Transition repeat_start(const ArmingState& arming);
  Transition explore_start(const ArmingState& arming);
  // REPEAT/EXPLORE reached their goal.
  Transition arrived();
  // REPEAT/EXPLORE came to the end of their path outside the goal tolerance: back to IDLE.
  Transition missed_goal();
  // An operator's stop: autonomous modes and TEACH return to IDLE.
  Transition stop();
  // Leaves FAULT or ESTOP. Refused while the e-stop is still asserted or a fault that latches
  // is still raised.
  Transition reset(const HealthFlags& flags, bool estop_active);

  // The e-stop input changed (debounced). Asserted -> ESTOP in this cycle.
  void estop(bool active);
  // The policy demanded brake-and-latch.
  void latch_fault(Health cause);

  // True once the e-stop has been released since the last stop (an arming condition).
  bool estop_released_since_stop() const { return estop_released_since_stop_; }

 private:
  Transition arm(Mode target, const ArmingState& arming);

  Mode mode_ = Mode::kBoot;
  Health fault_cause_ = Health::kOdometryStale;
  bool estop_active_ = false;
  bool estop_released_since_stop_ = true;
};

}  // namespace scooter::app
