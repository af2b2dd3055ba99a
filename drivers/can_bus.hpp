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
#include <vector>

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
  uint64_t rx_dropped = 0;  // frames lost before we read them (kernel overflow, broker)
  uint64_t tx_dropped = 0;  // writes that could not be queued (ENOBUFS, EAGAIN)
  uint64_t tx_errors = 0;   // writes that failed for another reason
  uint64_t bus_errors = 0;  // error frames / controller problems reported by the bus
  uint64_t malformed = 0;   // messages of the wrong size or shape, discarded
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

// What every backend may need; each takes what applies to it.
struct CanBusOptions {
  // IDs to receive (socketcan: kernel filters); empty receives every ID.
  std::vector<uint32_t> rx_ids;
  // Upper bound of messages taken from the OS per read() call, error frames included, so
  // a flooding peer cannot stretch a cycle.
  size_t max_messages_per_read = 64;
  // Reconnect/reopen backoff after the bus or broker went away: doubles from min to max.
  int64_t reconnect_min_ns = 100'000'000;
  int64_t reconnect_max_ns = 2'000'000'000;
};

// Opens a backend by URI: "socketcan:IF", "unix:PATH" or "replay:DIR" (a recording, see
// drivers/replay/; a corrupt one throws replay::RecordingError). Start-up only: throws
// std::runtime_error naming the URI and what was expected for an unknown scheme, an
// empty or invalid argument, or a device that cannot be opened.
std::unique_ptr<CanBus> open_can_bus(std::string_view uri, const CanBusOptions& options = {});

}  // namespace scooter::drivers
