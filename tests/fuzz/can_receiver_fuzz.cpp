// Fuzz target: the CAN receive path (DESIGN.md section 4) from the mock bus's wire format
// up: 16-byte kernel can_frame messages (from_kernel_frame, as the unix: and socketcan:
// backends convert them) or CanFrames of any ID, DLC and data, into one CanReceiver.
// Invariants: every frame is counted exactly once (accepted, wrong DLC, bad CRC, repeated
// counter or unknown ID); a message comes out only for an accepted frame; decoded values are
// finite; re-encoding a decoded message is stable, and for ODOMETRY (every bit defined)
// gives back the frame received.
//
// Input: byte 0 = mode. bit0: 0 = CanFrame records (u32 id, u8 dlc, 8 data bytes),
// 1 = kernel messages (u8 length, then that many bytes; only 16 bytes is a frame).
// bit1: repair the CRC of every frame first, so the counter and decode paths are reached.
// bit2: map the ID onto the five protocol IDs (id % 5), so most frames are known.
#include <linux/can.h>
#include <spdlog/spdlog.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <variant>

#include "drivers/can_bus.hpp"
#include "drivers/can_kernel_frame.hpp"
#include "drivers/can_protocol.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using namespace scooter::drivers;

struct Input {
  const uint8_t* data;
  size_t size;
  size_t at = 0;

  size_t left() const { return size - at; }
  uint8_t u8() { return data[at++]; }
  uint32_t u32() {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(u8()) << (8 * i);
    return v;
  }
};

constexpr std::array<uint32_t, 5> kProtocolIds = {0x110, 0x111, 0x210, 0x211, 0x700};

bool finite(const CanMessage& message) {
  return std::visit(
      [](const auto& m) {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, Odometry>) {
          return std::isfinite(m.travel_m) && std::isfinite(m.steering_rad);
        } else if constexpr (std::is_same_v<T, HeadState>) {
          return std::isfinite(m.pan_rad) && std::isfinite(m.pan_rate_rad_s);
        } else if constexpr (std::is_same_v<T, DriveCommand>) {
          return std::isfinite(m.speed_m_s) && std::isfinite(m.steering_rad);
        } else if constexpr (std::is_same_v<T, HeadCommand>) {
          return std::isfinite(m.target_pan_rad) && std::isfinite(m.max_rate_rad_s);
        } else {
          return true;
        }
      },
      message);
}

// The frame a message encodes to, with the received frame's ID and counter.
CanFrame reencode(const CanMessage& message, const CanFrame& received) {
  const uint8_t counter = alive_counter(received);
  return std::visit(
      [&](const auto& m) -> CanFrame {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, std::monostate>) {
          return CanFrame{};
        } else {
          return encode(m, received.id, counter);
        }
      },
      message);
}

CanMessage decode_as(const CanMessage& kind, const CanFrame& frame) {
  if (std::holds_alternative<Odometry>(kind)) return decode_odometry(frame);
  if (std::holds_alternative<HeadState>(kind)) return decode_head_state(frame);
  if (std::holds_alternative<DriveCommand>(kind)) return decode_drive_command(frame);
  if (std::holds_alternative<HeadCommand>(kind)) return decode_head_command(frame);
  if (auto heartbeat = decode_heartbeat(frame)) return *heartbeat;
  return std::monostate{};
}

struct Tally {
  uint64_t fed = 0;
  uint64_t messages = 0;
};

void feed(CanReceiver& receiver, Tally& tally, CanFrame frame) {
  frame.timestamp_ns = static_cast<int64_t>(tally.fed) * 1'000'000;
  ++tally.fed;
  const ReceivedMessage out = receiver.receive(frame);
  FUZZ_CHECK(out.timestamp_ns == frame.timestamp_ns, "the receive time is kept");
  if (std::holds_alternative<std::monostate>(out.message)) return;
  ++tally.messages;
  FUZZ_CHECK(frame.dlc == kCanProtocolDlc, "only 8-byte frames are decoded");
  FUZZ_CHECK(frame.data[kCrcByte] == frame_crc(frame.id, frame.data), "only good CRCs decode");
  FUZZ_CHECK(finite(out.message), "decoded values are finite");
  const CanFrame again = reencode(out.message, frame);
  FUZZ_CHECK(again.dlc == kCanProtocolDlc && again.id == frame.id, "re-encoded frame shape");
  const CanFrame twice = reencode(decode_as(out.message, again), frame);
  FUZZ_CHECK(twice.data == again.data, "decode and encode are stable after one round");
  if (std::holds_alternative<Odometry>(out.message)) {
    FUZZ_CHECK(again.data == frame.data, "ODOMETRY re-encodes to the frame received");
  }
}

void check_counts(const CanReceiver& receiver, const Tally& tally) {
  const CanReceiverCounts c = receiver.counts();
  uint64_t accepted = 0;
  uint64_t rejected_checks = 0;
  for (const RxCounts* r :
       {&c.odometry, &c.head_state, &c.drive_command, &c.head_command, &c.heartbeat}) {
    accepted += r->accepted;
    rejected_checks += r->wrong_dlc + r->bad_crc + r->repeated_counter;
  }
  FUZZ_CHECK(accepted + rejected_checks + c.unknown_id == tally.fed,
             "every frame is counted exactly once");
  FUZZ_CHECK(accepted - c.bad_value == tally.messages,
             "a message for each accepted frame with valid values");
  FUZZ_CHECK(c.rejected() >= rejected_checks, "rejected() covers the check failures");
  scooter::fuzz::note(
      "%llu frames: %llu accepted (%llu bad values), %llu unknown ID, "
      "%llu failed the checks, %llu messages",
      static_cast<unsigned long long>(tally.fed), static_cast<unsigned long long>(accepted),
      static_cast<unsigned long long>(c.bad_value), static_cast<unsigned long long>(c.unknown_id),
      static_cast<unsigned long long>(rejected_checks),
      static_cast<unsigned long long>(tally.messages));
}

}  // namespace

// Rejections are logged (rate-limited per receiver, and each input has a new receiver):
// silence them, or the log is all the fuzzer does.
extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  spdlog::set_level(spdlog::level::off);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  Input in{data, size};
  const uint8_t mode = in.u8();
  const bool kernel_messages = (mode & 1) != 0;
  const bool repair_crc = (mode & 2) != 0;
  const bool protocol_ids = (mode & 4) != 0;

  CanReceiver receiver;
  Tally tally;
  auto prepare = [&](CanFrame& frame) {
    if (protocol_ids) frame.id = kProtocolIds[frame.id % kProtocolIds.size()];
    if (repair_crc) frame.data[kCrcByte] = frame_crc(frame.id, frame.data);
  };

  if (kernel_messages) {
    while (in.left() > 0) {
      const size_t length = in.u8() % 64;
      if (length > in.left()) break;
      const uint8_t* message = in.data + in.at;
      in.at += length;
      if (length != sizeof(can_frame)) continue;  // the mock bus drops it as malformed
      can_frame raw{};
      std::memcpy(&raw, message, sizeof(raw));
      CanFrame frame;
      if (!from_kernel_frame(raw, frame)) {
        FUZZ_CHECK((raw.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0 ||
                       raw.len > CAN_MAX_DLEN,
                   "from_kernel_frame refuses only extended, remote, error or long frames");
        continue;
      }
      FUZZ_CHECK(frame.id <= CAN_SFF_MASK && frame.dlc <= CAN_MAX_DLEN, "an 11-bit data frame");
      for (size_t i = frame.dlc; i < frame.data.size(); ++i) {
        FUZZ_CHECK(frame.data[i] == 0, "bytes past the DLC are zero");
      }
      can_frame back{};
      FUZZ_CHECK(to_kernel_frame(frame, back), "a converted frame converts back");
      FUZZ_CHECK(back.can_id == (raw.can_id & CAN_SFF_MASK) && back.len == raw.len &&
                     std::memcmp(back.data, raw.data, raw.len) == 0,
                 "kernel frame round trip keeps ID, length and data");
      prepare(frame);
      feed(receiver, tally, frame);
    }
  } else {
    while (in.left() >= 13) {
      CanFrame frame;
      frame.id = in.u32();
      frame.dlc = in.u8();
      for (auto& byte : frame.data) byte = in.u8();
      prepare(frame);
      feed(receiver, tally, frame);
    }
  }
  check_counts(receiver, tally);
  return 0;
}
