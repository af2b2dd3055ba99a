// Whether the daemon knows where it is (issue 10 item 7): where its pose came from, whether a
// loaded visual map must relocalize it by itself before driving is armed, and whether a
// relocalization's covariance is trusted. Pure decisions on plain values (the loop calls them
// every cycle): no allocation, static reason texts.
#pragma once

#include <cstdint>
#include <string_view>

#include "app/health.hpp"
#include "app/visual_relocalizer.hpp"

namespace scooter::app {

// Where the pose estimate came from since start-up. A daemon starts with kUnknown: a pose
// persisted at shutdown is not evidence (the scooter may be pushed or carried while it is off,
// the kidnapped robot of Sim and Dudek 2001).
enum class PoseSource : uint8_t {
  kUnknown,      // nothing since start-up: the estimate is the start-up origin
  kTaught,       // a teach run of this process: the estimate is in the frame of its map
  kGiven,        // the operator's `pose` request (or the simulator's set_pose)
  kRelocalized,  // a trusted relocalization from the visual map
};
std::string_view to_string(PoseSource source);
bool is_trusted(PoseSource source);

// A relocalization result is trusted when its position standard deviation (the largest axis
// of its covariance) is within the trust: otherwise the operator is asked.
Relocalization::State trust_decision(double sigma_m, double trust_sigma_m);

struct StartRelocalizeInput {
  bool enabled = true;      // visual_map.relocalize_at_start
  Mode mode = Mode::kBoot;  // the daemon's
  PoseSource pose = PoseSource::kUnknown;
  bool map_with_visual_map = false;  // the installed map came with its visual map, installed
  bool attempted = false;            // a start-up relocalization ran for this map already
  Relocalization::State relocalization = Relocalization::State::kNone;
};
// The daemon starts a relocalization by itself: IDLE, a map with its visual map and no trusted
// pose, once per loaded map, when none is under way.
bool should_relocalize_at_start(const StartRelocalizeInput& in);

// Why goto/repeat may not drive now for lack of a pose (empty: they may). A map without a
// visual map keeps the teach-and-repeat assumption that the scooter starts where the teach run
// started (Kidono et al.); with a visual map the pose must be trusted first.
std::string_view pose_refusal(PoseSource pose, bool map_with_visual_map,
                              Relocalization::State relocalization);

}  // namespace scooter::app
