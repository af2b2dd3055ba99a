// The scooter's CAN frames (DESIGN.md section 4): typed messages in SI units, their
// encoding with the alive counter and the CRC-8 SAE J1850, and the receive checks.
// Shared by the daemon and the simulator's mock ECU. Allocation-free and no throw.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <variant>

#include "drivers/can_bus.hpp"
#include "rt/log.hpp"

namespace scooter::drivers {

// Every ID is configurable; these are the defaults of DESIGN.md section 4.
struct CanIds {
  uint32_t odometry = 0x110;
  uint32_t head_state = 0x111;
  uint32_t drive_command = 0x210;
  uint32_t head_command = 0x211;
  uint32_t heartbeat = 0x700;
};

inline constexpr uint8_t kCanProtocolDlc = 8;
inline constexpr size_t kCounterByte = 6;  // alive counter in its low nibble
inline constexpr size_t kCrcByte = 7;

// Scalings on the wire.
inline constexpr double kTravelMPerBit = 1e-4;     // 0.1 mm
inline constexpr double kAngleDegPerBit = 0.01;    // 0.01 deg (and 0.01 deg/s for rates)
inline constexpr double kSpeedMPerSPerBit = 1e-3;  // 1 mm/s

// ECU -> daemon, 100 Hz. travel_m is the front wheel's travel as the wrapping int32
// counter carries it (range +-214748 m); use travel_delta_m() for increments.
struct Odometry {
  double travel_m = 0.0;
  double steering_rad = 0.0;  // + = left
  bool manual = false;        // a person drives
  bool drive_enabled = false;
  bool brake = false;
  bool ecu_fault = false;
};

// Head -> daemon, 100 Hz.
struct HeadState {
  double pan_rad = 0.0;  // + = left
  double pan_rate_rad_s = 0.0;
  bool moving = false;
  bool fault = false;
  bool at_limit = false;
};

// Daemon -> ECU, every cycle.
struct DriveCommand {
  double speed_m_s = 0.0;  // + = forward
  double steering_rad = 0.0;
  bool enable = false;
  bool brake = false;
};

// Daemon -> head, every cycle.
struct HeadCommand {
  double target_pan_rad = 0.0;
  double max_rate_rad_s = 0.0;  // >= 0
};

enum class HeartbeatMode : uint8_t {
  kBoot = 0,
  kIdle = 1,
  kTeach = 2,
  kRepeat = 3,
  kExplore = 4,
  kFault = 5,
  kEstop = 6,
};

const char* to_string(HeartbeatMode mode);

// Daemon -> all, 10 Hz.
struct Heartbeat {
  HeartbeatMode mode = HeartbeatMode::kBoot;
  uint8_t fault_bits = 0;
  uint32_t deadline_misses = 0;  // saturates at 65535 on the wire
};

// CRC-8 SAE J1850: poly 0x1D, init 0xFF, final XOR 0xFF, not reflected.
// Check value of "123456789" is 0x4B.
uint8_t crc8_sae_j1850(std::span<const uint8_t> bytes);

// The frame CRC of DESIGN.md section 4: over data bytes 0-6, then the low byte of the ID.
uint8_t frame_crc(uint32_t id, const std::array<uint8_t, 8>& data);

// Wrap-safe increment of the odometry travel counter from `from_m` to `to_m`, both as
// decoded from ODOMETRY frames.
double travel_delta_m(double from_m, double to_m);

// Encoders: fill bytes 0-5 (and the high nibble of byte 6), put `counter` (mod 16) in the
// low nibble of byte 6 and the CRC in byte 7. Values out of a field's range saturate;
// travel wraps. Non-finite values encode as 0. timestamp_ns of the result is 0.
CanFrame encode(const Odometry& message, uint32_t id, uint8_t counter);
CanFrame encode(const HeadState& message, uint32_t id, uint8_t counter);
CanFrame encode(const DriveCommand& message, uint32_t id, uint8_t counter);
CanFrame encode(const HeadCommand& message, uint32_t id, uint8_t counter);
CanFrame encode(const Heartbeat& message, uint32_t id, uint8_t counter);

// Decoders: interpret the data bytes (no DLC, CRC or counter check: that is RxChecker's
// job). decode_heartbeat is nullopt for a mode byte outside HeartbeatMode.
Odometry decode_odometry(const CanFrame& frame);
HeadState decode_head_state(const CanFrame& frame);
DriveCommand decode_drive_command(const CanFrame& frame);
HeadCommand decode_head_command(const CanFrame& frame);
std::optional<Heartbeat> decode_heartbeat(const CanFrame& frame);

inline uint8_t alive_counter(const CanFrame& frame) {
  return frame.data[kCounterByte] & 0x0F;
}

// One sender's alive counter for one frame ID: 0, 1, ..., 15, 0, ...
class AliveCounter {
 public:
  uint8_t next() {
    const uint8_t value = value_;
    value_ = static_cast<uint8_t>((value_ + 1) & 0x0F);
    return value;
  }

 private:
  uint8_t value_ = 0;
};

// Encodes every message of one sender with its own counter per ID.
class CanEncoder {
 public:
  explicit CanEncoder(const CanIds& ids = {}) : ids_(ids) {}

  CanFrame operator()(const Odometry& m) { return encode(m, ids_.odometry, odometry_.next()); }
  CanFrame operator()(const HeadState& m) { return encode(m, ids_.head_state, head_state_.next()); }
  CanFrame operator()(const DriveCommand& m) {
    return encode(m, ids_.drive_command, drive_command_.next());
  }
  CanFrame operator()(const HeadCommand& m) {
    return encode(m, ids_.head_command, head_command_.next());
  }
  CanFrame operator()(const Heartbeat& m) { return encode(m, ids_.heartbeat, heartbeat_.next()); }

  const CanIds& ids() const { return ids_; }

 private:
  CanIds ids_;
  AliveCounter odometry_, head_state_, drive_command_, head_command_, heartbeat_;
};

enum class RxVerdict : uint8_t { kAccepted, kWrongDlc, kBadCrc, kRepeatedCounter };

const char* to_string(RxVerdict verdict);

struct RxCounts {
  uint64_t accepted = 0;
  uint64_t wrong_dlc = 0;
  uint64_t bad_crc = 0;
  uint64_t repeated_counter = 0;
  uint64_t lost = 0;  // frames missing according to skipped counters (accepted anyway)
};

// The receive checks of one frame ID (DESIGN.md section 4): a wrong DLC, a bad CRC or a
// repeated counter is rejected and counted; a skipped counter is accepted and the
// missing frames are counted as lost. The first frame (and the first after reset())
// accepts any counter.
class RxChecker {
 public:
  explicit RxChecker(uint32_t id = 0) : id_(id) {}

  RxVerdict check(const CanFrame& frame);
  // Forget the last counter, e.g. after the sender was silent long enough to have restarted.
  void reset() { have_last_ = false; }

  uint32_t id() const { return id_; }
  const RxCounts& counts() const { return counts_; }

 private:
  uint32_t id_;
  bool have_last_ = false;
  uint8_t last_counter_ = 0;
  RxCounts counts_;
};

using CanMessage =
    std::variant<std::monostate, Odometry, HeadState, DriveCommand, HeadCommand, Heartbeat>;

// A checked, decoded frame. message is std::monostate when the frame was rejected.
struct ReceivedMessage {
  CanMessage message;
  int64_t timestamp_ns = 0;
};

struct CanReceiverCounts {
  RxCounts odometry, head_state, drive_command, head_command, heartbeat;
  uint64_t unknown_id = 0;
  uint64_t bad_value = 0;  // passed the checks but a field is invalid (heartbeat mode)
  uint64_t rejected() const;
};

// Dispatches received frames by ID to one RxChecker each and decodes those accepted.
// Rejections are counted and logged at most once a second.
class CanReceiver {
 public:
  explicit CanReceiver(const CanIds& ids = {});

  ReceivedMessage receive(const CanFrame& frame);
  CanReceiverCounts counts() const;
  const CanIds& ids() const { return ids_; }
  // See RxChecker::reset(); for every ID.
  void reset();

 private:
  void log_rejection(const CanFrame& frame, const char* why);

  CanIds ids_;
  RxChecker odometry_, head_state_, drive_command_, head_command_, heartbeat_;
  uint64_t unknown_id_ = 0;
  uint64_t bad_value_ = 0;
  rt::RateLimiter log_limiter_;
};

}  // namespace scooter::drivers
