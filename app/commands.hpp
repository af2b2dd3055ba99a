// Requests from ordinary threads (control socket, teach button handler, simulator script) to
// the loop, and the loop's answers. Plain values: they cross a lock-free queue.
#pragma once

#include <cstdint>
#include <string_view>

#include "planning/exploration.hpp"

namespace scooter::app {

struct DaemonCommand {
  enum class Kind : uint8_t {
    kTeachStart,
    kTeachStop,
    kRepeat,
    kGoto,
    kStop,
    kReset,
    kTeleop,
    kMapHold,     // map save: the loop stops writing its map until Daemon::release_map()
    kRelocalize,  // issue 10 item 7: the pose from the loaded visual map (pan sweep)
    kExplore,     // issue 10 item 6: build the visual map with an exploration policy
    kSetPose,     // the operator gives the pose (x_m, y_m, heading_rad)
  };
  Kind kind = Kind::kStop;
  uint64_t id = 0;  // echoed in the result
  // kGoto: the goal; heading is optional. kSetPose: the pose; heading required.
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;
  bool has_heading = false;
  // kTeleop: a request that expires after timeout_ms without a newer one (dead man).
  double speed_m_s = 0.0;
  double steering_rad = 0.0;
  int64_t timeout_ns = 300'000'000;
  // kExplore: the policy and the limits (0: the explore.max_images / explore.max_steps keys).
  planning::ExplorationPolicy policy = planning::ExplorationPolicy::kSeedSpreader;
  int max_images = 0;
  int max_steps = 0;
};

struct CommandResult {
  uint64_t id = 0;
  bool accepted = false;
  std::string_view reason;  // static text: why it was refused
};

std::string_view to_string(DaemonCommand::Kind kind);

}  // namespace scooter::app
