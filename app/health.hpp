// Health flags and the safety policy (DESIGN.md section 10). Detection is kept apart from
// policy, as PX4 does: checks set named flags; one small policy turns the set flags into one
// ordered action. The flags' bit positions are the HEARTBEAT fault bits (byte 1).
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

namespace scooter::app {

enum class Health : uint8_t {
  kOdometryStale = 0,   // no valid ODOMETRY within safety.odometry_stale_ms
  kHeadStale = 1,       // no valid HEAD_STATE within safety.head_stale_ms
  kCanFault = 2,        // bus-off, disconnected or a write failure
  kCameraStale = 3,     // no stereo pair within safety.camera_stale_ms
  kLocalization = 4,    // pose covariance over its limit
  kCrossTrack = 5,      // cross-track error over its limit
  kDeadlineMisses = 6,  // a streak of missed deadlines
  kNoPath = 7,          // the planner found no path
  kEcuFault = 8,        // the ECU reports a fault
  kEncoderJump = 9,     // an impossible odometry jump
};
inline constexpr int kHealthCount = 10;

std::string_view to_string(Health health);

// Ordered: a larger action includes the smaller ones.
enum class Action : uint8_t { kNone = 0, kWarn = 1, kSlow = 2, kStop = 3, kBrakeAndLatch = 4 };

std::string_view to_string(Action action);

enum class Mode : uint8_t {
  kBoot = 0,
  kIdle = 1,
  kTeach = 2,
  kRepeat = 3,
  kExplore = 4,
  kFault = 5,
  kEstop = 6,
};

std::string_view to_string(Mode mode);
// True for the modes in which the daemon commands motion.
constexpr bool is_autonomous(Mode mode) {
  return mode == Mode::kRepeat || mode == Mode::kExplore;
}
// True for the modes in which the pose is localized against the map.
constexpr bool is_localizing(Mode mode) {
  return mode == Mode::kTeach || is_autonomous(mode);
}

// The set of raised flags with their change events. No allocation; safe in the loop.
class HealthFlags {
 public:
  // Sets or clears a flag; returns true when this changed it (a "lost"/"regained" event).
  bool set(Health health, bool raised);
  bool raised(Health health) const { return (bits_ >> static_cast<int>(health)) & 1u; }
  uint32_t bits() const { return bits_; }
  bool any() const { return bits_ != 0; }
  // The low eight flags as carried in HEARTBEAT byte 1.
  uint8_t heartbeat_bits() const { return static_cast<uint8_t>(bits_ & 0xffu); }

 private:
  uint32_t bits_ = 0;
};

// The policy: what a raised flag means in a mode. Pure function; the table is in health.cpp.
Action action_for(Health health, Mode mode);
// The largest action over all raised flags, and which flag demanded it.
struct PolicyDecision {
  Action action = Action::kNone;
  Health cause = Health::kOdometryStale;  // meaningful when action != kNone
};
PolicyDecision decide(const HealthFlags& flags, Mode mode);

}  // namespace scooter::app
