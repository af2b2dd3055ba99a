// The kernel's struct can_frame (<linux/can.h>) as both SocketCAN and the mock bus carry
// it, converted to and from CanFrame. Internal to drivers/: nothing above includes it.
#pragma once

#include <linux/can.h>

#include <cstring>

#include "drivers/can_bus.hpp"

namespace scooter::drivers {

static_assert(sizeof(can_frame) == 16, "one mock-bus message is one 16-byte struct can_frame");

// False for a frame our protocol does not carry: extended or remote frames, error frames,
// or a length over 8.
inline bool from_kernel_frame(const can_frame& raw, CanFrame& frame) {
  if ((raw.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0) return false;
  if (raw.len > CAN_MAX_DLEN) return false;
  frame.id = raw.can_id & CAN_SFF_MASK;
  frame.dlc = raw.len;
  frame.data = {};
  std::memcpy(frame.data.data(), raw.data, raw.len);
  return true;
}

// False for an ID that is not 11-bit or a DLC over 8.
inline bool to_kernel_frame(const CanFrame& frame, can_frame& raw) {
  if (frame.id > CAN_SFF_MASK || frame.dlc > CAN_MAX_DLEN) return false;
  raw = can_frame{};
  raw.can_id = frame.id;
  raw.len = frame.dlc;
  std::memcpy(raw.data, frame.data.data(), frame.dlc);
  return true;
}

}  // namespace scooter::drivers
