// The CAN bus as the loop sees it: non-blocking bounded reads of timestamped frames,
// writes that never block, and a bus state. Backends (DESIGN.md section 4) are chosen
// by URI: socketcan:IF, unix:PATH (mock bus), sim, replay:DIR.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

namespace scooter::drivers {

// One classic CAN frame (11-bit ID, up to 8 data bytes) with its receive time.
struct CanFrame {
  uint32_t id = 0;
  uint8_t dlc = 0;
  std::array<uint8_t, 8> data{};
  int64_t timestamp_ns = 0;  // CLOCK_MONOTONIC (or simulation time) when received/sent
};

enum class BusState : uint8_t { kOk, kErrorWarning, kErrorPassive, kBusOff, kDisconnected };

const char* to_string(BusState state);

struct CanStats {
  uint64_t rx_frames = 0;
  uint64_t tx_frames = 0;
  uint64_t rx_dropped = 0;   // frames lost before we read them (kernel overflow, broker)
  uint64_t tx_dropped = 0;   // writes that could not be queued (ENOBUFS, EAGAIN)
  uint64_t tx_errors = 0;    // writes that failed for another reason
  uint64_t bus_errors = 0;   // error frames / controller problems reported by the bus
  uint64_t malformed = 0;    // messages of the wrong size or shape, discarded
  uint64_t reconnects = 0;
};

class CanBus {
 public:
  virtual ~CanBus() = default;

  // Reads at most out.size() frames that have arrived; never blocks. Returns the count.
  virtual size_t read(std::span<CanFrame> out) = 0;
  // Queues one frame for sending; never blocks. False when it could not be queued
  // (counted in stats()).
  virtual bool write(const CanFrame& frame) = 0;
  virtual BusState state() const = 0;
  virtual CanStats stats() const = 0;
  // Called once per cycle outside read/write: reconnects, state polling. Never blocks.
  virtual void service(int64_t now_ns) { (void)now_ns; }
};

}  // namespace scooter::drivers
