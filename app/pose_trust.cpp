// Where the pose came from and the decisions on it (see pose_trust.hpp).
#include "app/pose_trust.hpp"

namespace scooter::app {

std::string_view to_string(PoseSource source) {
  switch (source) {
    case PoseSource::kUnknown:
      return "unknown";
    case PoseSource::kTaught:
      return "taught";
    case PoseSource::kGiven:
      return "given";
    case PoseSource::kRelocalized:
      return "relocalized";
  }
  return "unknown";
}

bool is_trusted(PoseSource source) {
  return source != PoseSource::kUnknown;
}

Relocalization::State trust_decision(double sigma_m, double trust_sigma_m) {
  // A NaN sigma is never within the trust.
  return sigma_m <= trust_sigma_m ? Relocalization::State::kTrusted
                                  : Relocalization::State::kUncertain;
}

bool should_relocalize_at_start(const StartRelocalizeInput& in) {
  using State = Relocalization::State;
  if (!in.enabled || in.mode != Mode::kIdle || is_trusted(in.pose)) return false;
  if (!in.map_with_visual_map || in.attempted) return false;
  return in.relocalization != State::kSweeping && in.relocalization != State::kEstimating;
}

std::string_view pose_refusal(PoseSource pose, bool map_with_visual_map,
                              Relocalization::State relocalization) {
  using State = Relocalization::State;
  if (is_trusted(pose) || !map_with_visual_map) return {};
  switch (relocalization) {
    case State::kSweeping:
    case State::kEstimating:
      return "no trusted pose yet: relocalizing from the visual map; wait for it (status shows "
             "the result)";
    case State::kUncertain:
      return "no trusted pose: relocalization uncertain: ask the operator to give the pose "
             "(pose X Y HEADING_DEG) or relocalize again";
    case State::kFailed:
      return "no trusted pose: relocalization failed: give the pose (pose X Y HEADING_DEG) or "
             "relocalize again";
    case State::kNone:
    case State::kCancelled:
    case State::kTrusted:  // trusted sets the source; here only if the pose was lost since
      break;
  }
  return "no trusted pose: relocalize (relocalize) or give the pose (pose X Y HEADING_DEG) first";
}

}  // namespace scooter::app
