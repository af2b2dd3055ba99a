// scooterctl teleop: drive the scooter from the keyboard (arrow keys) in a raw-mode terminal.
// Every key sends a teleop request that the daemon obeys for 300 ms (its dead man); no key
// for that long and the scooter stops, and the set speed here drops to zero too.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "app/scooterctl_client.hpp"

namespace scooter::app {

enum class TeleopKey { kFaster, kSlower, kLeft, kRight, kHalt, kCenter, kQuit };

// Decodes the bytes a terminal sends: arrows (ESC [ A..D and ESC O A..D), w/a/s/d, space
// (halt), c (center the steering), q, Ctrl-C, Ctrl-D or a lone ESC (quit). Other bytes are
// ignored. `pending` keeps an escape sequence cut off at the end of `bytes` for the next call.
std::vector<TeleopKey> decode_keys(std::string_view bytes, std::string& pending);

struct TeleopSetpoint {
  double speed_m_s = 0.0;
  double steering_deg = 0.0;
};

struct TeleopSteps {
  double speed_step_m_s = 0.1;
  double steering_step_deg = 5.0;
  double max_speed_m_s = 0.5;
  double max_steering_deg = 30.0;
};

// Applies one key (kQuit leaves the set point unchanged). Up = faster forward, left = steer
// left (+, REP-103), both clamped to the steps' limits.
TeleopSetpoint apply_key(TeleopSetpoint setpoint, TeleopKey key, const TeleopSteps& steps);

// Runs the interactive session on the terminal at stdin; returns scooterctl's exit code.
int run_teleop(ControlClient& client, const TeleopSteps& steps);

}  // namespace scooter::app
