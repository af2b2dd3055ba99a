// Encoding, decoding and receive checks of the scooter's CAN frames (see can_protocol.hpp,
// DESIGN.md section 4). Little-endian fields; saturating scalings; travel wraps.
#include "drivers/can_protocol.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <numbers>

namespace scooter::drivers {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

constexpr std::array<uint8_t, 256> make_crc_table() {
  std::array<uint8_t, 256> table{};
  for (int i = 0; i < 256; ++i) {
    auto crc = static_cast<uint8_t>(i);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x80) != 0 ? static_cast<uint8_t>((crc << 1) ^ 0x1D)
                              : static_cast<uint8_t>(crc << 1);
    }
    table[static_cast<size_t>(i)] = crc;
  }
  return table;
}

constexpr std::array<uint8_t, 256> kCrcTable = make_crc_table();

uint8_t crc_step(uint8_t crc, uint8_t byte) {
  return kCrcTable[crc ^ byte];
}

// Rounds to the nearest integer and clamps to [lo, hi]; NaN becomes 0.
int64_t saturate(double value, int64_t lo, int64_t hi) {
  if (std::isnan(value)) return 0;
  if (value <= static_cast<double>(lo)) return lo;
  if (value >= static_cast<double>(hi)) return hi;
  return std::llround(value);
}

int16_t to_i16(double value) {
  return static_cast<int16_t>(
      saturate(value, std::numeric_limits<int16_t>::min(), std::numeric_limits<int16_t>::max()));
}

uint16_t to_u16(double value) {
  return static_cast<uint16_t>(saturate(value, 0, std::numeric_limits<uint16_t>::max()));
}

// Travel in 0.1 mm modulo 2^32, as the ECU's wrapping counter carries it.
uint32_t travel_ticks(double travel_m) {
  if (!std::isfinite(travel_m)) return 0;
  constexpr double kModulus = 4294967296.0;
  const double ticks = std::fmod(std::round(travel_m / kTravelMPerBit), kModulus);
  return static_cast<uint32_t>(static_cast<uint64_t>(static_cast<int64_t>(ticks)));
}

int16_t angle_bits(double rad) {
  return to_i16(rad * kDegPerRad / kAngleDegPerBit);
}
double angle_rad(int16_t bits) {
  return bits * kAngleDegPerBit / kDegPerRad;
}

void put_u16(std::array<uint8_t, 8>& data, size_t at, uint16_t value) {
  data[at] = static_cast<uint8_t>(value & 0xFF);
  data[at + 1] = static_cast<uint8_t>(value >> 8);
}

void put_i16(std::array<uint8_t, 8>& data, size_t at, int16_t value) {
  put_u16(data, at, static_cast<uint16_t>(value));
}

void put_u32(std::array<uint8_t, 8>& data, size_t at, uint32_t value) {
  for (size_t i = 0; i < 4; ++i) data[at + i] = static_cast<uint8_t>(value >> (8 * i));
}

uint16_t get_u16(const std::array<uint8_t, 8>& data, size_t at) {
  return static_cast<uint16_t>(data[at] | (data[at + 1] << 8));
}

int16_t get_i16(const std::array<uint8_t, 8>& data, size_t at) {
  return static_cast<int16_t>(get_u16(data, at));
}

int32_t get_i32(const std::array<uint8_t, 8>& data, size_t at) {
  uint32_t value = 0;
  for (size_t i = 0; i < 4; ++i) value |= static_cast<uint32_t>(data[at + i]) << (8 * i);
  return static_cast<int32_t>(value);
}

uint8_t bit(bool value, int position) {
  return static_cast<uint8_t>(value ? 1U << position : 0U);
}
bool has_bit(uint8_t byte, int position) {
  return ((byte >> position) & 1U) != 0;
}

// Completes a frame whose bytes 0-5 and byte 6's high nibble are set.
CanFrame finish(uint32_t id, std::array<uint8_t, 8> data, uint8_t counter) {
  CanFrame frame;
  frame.id = id;
  frame.dlc = kCanProtocolDlc;
  data[kCounterByte] = static_cast<uint8_t>((data[kCounterByte] & 0xF0) | (counter & 0x0F));
  data[kCrcByte] = frame_crc(id, data);
  frame.data = data;
  return frame;
}

void add(RxCounts& sum, const RxCounts& part) {
  sum.accepted += part.accepted;
  sum.wrong_dlc += part.wrong_dlc;
  sum.bad_crc += part.bad_crc;
  sum.repeated_counter += part.repeated_counter;
  sum.lost += part.lost;
}

}  // namespace

const char* to_string(HeartbeatMode mode) {
  switch (mode) {
    case HeartbeatMode::kBoot:
      return "boot";
    case HeartbeatMode::kIdle:
      return "idle";
    case HeartbeatMode::kTeach:
      return "teach";
    case HeartbeatMode::kRepeat:
      return "repeat";
    case HeartbeatMode::kExplore:
      return "explore";
    case HeartbeatMode::kFault:
      return "fault";
    case HeartbeatMode::kEstop:
      return "estop";
  }
  return "invalid";
}

const char* to_string(RxVerdict verdict) {
  switch (verdict) {
    case RxVerdict::kAccepted:
      return "accepted";
    case RxVerdict::kWrongDlc:
      return "wrong DLC";
    case RxVerdict::kBadCrc:
      return "bad CRC";
    case RxVerdict::kRepeatedCounter:
      return "repeated counter";
  }
  return "invalid";
}

uint8_t crc8_sae_j1850(std::span<const uint8_t> bytes) {
  uint8_t crc = 0xFF;
  for (const uint8_t byte : bytes) crc = crc_step(crc, byte);
  return static_cast<uint8_t>(crc ^ 0xFF);
}

uint8_t frame_crc(uint32_t id, const std::array<uint8_t, 8>& data) {
  uint8_t crc = 0xFF;
  for (size_t i = 0; i < kCrcByte; ++i) crc = crc_step(crc, data[i]);
  crc = crc_step(crc, static_cast<uint8_t>(id & 0xFF));
  return static_cast<uint8_t>(crc ^ 0xFF);
}

double travel_delta_m(double from_m, double to_m) {
  const auto ticks = static_cast<int32_t>(travel_ticks(to_m) - travel_ticks(from_m));
  return ticks * kTravelMPerBit;
}

CanFrame encode(const Odometry& message, uint32_t id, uint8_t counter) {
  std::array<uint8_t, 8> data{};
  put_u32(data, 0, travel_ticks(message.travel_m));
  put_i16(data, 4, angle_bits(message.steering_rad));
  data[kCounterByte] = bit(message.manual, 4) | bit(message.drive_enabled, 5) |
                       bit(message.brake, 6) | bit(message.ecu_fault, 7);
  return finish(id, data, counter);
}

CanFrame encode(const HeadState& message, uint32_t id, uint8_t counter) {
  std::array<uint8_t, 8> data{};
  put_i16(data, 0, angle_bits(message.pan_rad));
  put_i16(data, 2, angle_bits(message.pan_rate_rad_s));
  data[4] = bit(message.moving, 0) | bit(message.fault, 1) | bit(message.at_limit, 2);
  return finish(id, data, counter);
}

CanFrame encode(const DriveCommand& message, uint32_t id, uint8_t counter) {
  std::array<uint8_t, 8> data{};
  put_i16(data, 0, to_i16(message.speed_m_s / kSpeedMPerSPerBit));
  put_i16(data, 2, angle_bits(message.steering_rad));
  data[4] = bit(message.enable, 0) | bit(message.brake, 1);
  return finish(id, data, counter);
}

CanFrame encode(const HeadCommand& message, uint32_t id, uint8_t counter) {
  std::array<uint8_t, 8> data{};
  put_i16(data, 0, angle_bits(message.target_pan_rad));
  put_u16(data, 2, to_u16(message.max_rate_rad_s * kDegPerRad / kAngleDegPerBit));
  return finish(id, data, counter);
}

CanFrame encode(const Heartbeat& message, uint32_t id, uint8_t counter) {
  std::array<uint8_t, 8> data{};
  data[0] = static_cast<uint8_t>(message.mode);
  data[1] = message.fault_bits;
  put_u16(data, 2, static_cast<uint16_t>(std::min<uint32_t>(message.deadline_misses, 0xFFFF)));
  return finish(id, data, counter);
}

Odometry decode_odometry(const CanFrame& frame) {
  const auto& d = frame.data;
  Odometry m;
  m.travel_m = get_i32(d, 0) * kTravelMPerBit;
  m.steering_rad = angle_rad(get_i16(d, 4));
  m.manual = has_bit(d[kCounterByte], 4);
  m.drive_enabled = has_bit(d[kCounterByte], 5);
  m.brake = has_bit(d[kCounterByte], 6);
  m.ecu_fault = has_bit(d[kCounterByte], 7);
  return m;
}

HeadState decode_head_state(const CanFrame& frame) {
  const auto& d = frame.data;
  HeadState m;
  m.pan_rad = angle_rad(get_i16(d, 0));
  m.pan_rate_rad_s = angle_rad(get_i16(d, 2));
  m.moving = has_bit(d[4], 0);
  m.fault = has_bit(d[4], 1);
  m.at_limit = has_bit(d[4], 2);
  return m;
}

DriveCommand decode_drive_command(const CanFrame& frame) {
  const auto& d = frame.data;
  DriveCommand m;
  m.speed_m_s = get_i16(d, 0) * kSpeedMPerSPerBit;
  m.steering_rad = angle_rad(get_i16(d, 2));
  m.enable = has_bit(d[4], 0);
  m.brake = has_bit(d[4], 1);
  return m;
}

HeadCommand decode_head_command(const CanFrame& frame) {
  const auto& d = frame.data;
  HeadCommand m;
  m.target_pan_rad = angle_rad(get_i16(d, 0));
  m.max_rate_rad_s = get_u16(d, 2) * kAngleDegPerBit / kDegPerRad;
  return m;
}

std::optional<Heartbeat> decode_heartbeat(const CanFrame& frame) {
  const auto& d = frame.data;
  if (d[0] > static_cast<uint8_t>(HeartbeatMode::kEstop)) return std::nullopt;
  Heartbeat m;
  m.mode = static_cast<HeartbeatMode>(d[0]);
  m.fault_bits = d[1];
  m.deadline_misses = get_u16(d, 2);
  return m;
}

RxVerdict RxChecker::check(const CanFrame& frame) {
  if (frame.dlc != kCanProtocolDlc) {
    ++counts_.wrong_dlc;
    return RxVerdict::kWrongDlc;
  }
  if (frame.data[kCrcByte] != frame_crc(frame.id, frame.data)) {
    ++counts_.bad_crc;
    return RxVerdict::kBadCrc;
  }
  const uint8_t counter = alive_counter(frame);
  if (have_last_) {
    const auto step = static_cast<uint8_t>((counter - last_counter_) & 0x0F);
    if (step == 0) {
      ++counts_.repeated_counter;
      return RxVerdict::kRepeatedCounter;
    }
    counts_.lost += step - 1U;
  }
  have_last_ = true;
  last_counter_ = counter;
  ++counts_.accepted;
  return RxVerdict::kAccepted;
}

uint64_t CanReceiverCounts::rejected() const {
  RxCounts sum;
  for (const RxCounts* part : {&odometry, &head_state, &drive_command, &head_command, &heartbeat}) {
    add(sum, *part);
  }
  return sum.wrong_dlc + sum.bad_crc + sum.repeated_counter + unknown_id + bad_value;
}

CanReceiver::CanReceiver(const CanIds& ids)
    : ids_(ids),
      odometry_(ids.odometry),
      head_state_(ids.head_state),
      drive_command_(ids.drive_command),
      head_command_(ids.head_command),
      heartbeat_(ids.heartbeat) {}

void CanReceiver::log_rejection(const CanFrame& frame, const char* why) {
  if (auto count = log_limiter_.allow(frame.timestamp_ns)) {
    spdlog::warn("CAN: rejected frame 0x{:03X} (dlc {}): {} ({} rejections since last report)",
                 frame.id, frame.dlc, why, *count);
  }
}

ReceivedMessage CanReceiver::receive(const CanFrame& frame) {
  ReceivedMessage out;
  out.timestamp_ns = frame.timestamp_ns;
  RxChecker* checker = nullptr;
  if (frame.id == ids_.odometry) {
    checker = &odometry_;
  } else if (frame.id == ids_.head_state) {
    checker = &head_state_;
  } else if (frame.id == ids_.drive_command) {
    checker = &drive_command_;
  } else if (frame.id == ids_.head_command) {
    checker = &head_command_;
  } else if (frame.id == ids_.heartbeat) {
    checker = &heartbeat_;
  } else {
    ++unknown_id_;
    log_rejection(frame, "unknown ID");
    return out;
  }
  const RxVerdict verdict = checker->check(frame);
  if (verdict != RxVerdict::kAccepted) {
    log_rejection(frame, to_string(verdict));
    return out;
  }
  if (checker == &odometry_) {
    out.message = decode_odometry(frame);
  } else if (checker == &head_state_) {
    out.message = decode_head_state(frame);
  } else if (checker == &drive_command_) {
    out.message = decode_drive_command(frame);
  } else if (checker == &head_command_) {
    out.message = decode_head_command(frame);
  } else if (auto heartbeat = decode_heartbeat(frame)) {
    out.message = *heartbeat;
  } else {
    ++bad_value_;
    log_rejection(frame, "heartbeat mode out of range");
  }
  return out;
}

CanReceiverCounts CanReceiver::counts() const {
  CanReceiverCounts counts;
  counts.odometry = odometry_.counts();
  counts.head_state = head_state_.counts();
  counts.drive_command = drive_command_.counts();
  counts.head_command = head_command_.counts();
  counts.heartbeat = heartbeat_.counts();
  counts.unknown_id = unknown_id_;
  counts.bad_value = bad_value_;
  return counts;
}

void CanReceiver::reset() {
  for (RxChecker* checker :
       {&odometry_, &head_state_, &drive_command_, &head_command_, &heartbeat_}) {
    checker->reset();
  }
}

}  // namespace scooter::drivers
