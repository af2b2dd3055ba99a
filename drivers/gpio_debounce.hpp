// Software debounce shared by every GPIO backend: a raw level must stay unchanged for the
// debounce time before it becomes the debounced level, and the change is then reported
// once. Fixed-size, allocation-free: used in the loop.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "drivers/gpio_lines.hpp"

namespace scooter::drivers {

// A debounced change: the new level and the time its stable period began (the edge).
struct SettledLevel {
  bool active = false;
  int64_t since_ns = 0;
};

class Debouncer {
 public:
  Debouncer() = default;
  Debouncer(int64_t debounce_ns, bool initial_level, int64_t now_ns);

  // The raw level is `level` from t_ns on. Edges arrive in time order; an edge older than
  // the previous one is treated as happening at the previous one's time. When the level
  // that held before t_ns had been stable for the debounce time and differs from the
  // debounced level, that change is returned (it settled before this edge).
  std::optional<SettledLevel> feed(bool level, int64_t t_ns);
  // Settles the current raw level if it has been stable for the debounce time at now_ns.
  std::optional<SettledLevel> settle(int64_t now_ns);

  bool level() const { return level_; }
  bool raw() const { return raw_; }
  int64_t raw_since_ns() const { return raw_since_ns_; }

 private:
  int64_t debounce_ns_ = 0;
  bool level_ = false;  // debounced
  bool raw_ = false;
  int64_t raw_since_ns_ = 0;
};

// A fixed ring of pending events between the backend's intake and poll_events(); when it is
// full the oldest event is dropped (the levels stay right, only history is lost) and counted.
class GpioEventQueue {
 public:
  static constexpr size_t kCapacity = 32;

  void push(const GpioEvent& event);
  size_t pop(std::span<GpioEvent> out);
  size_t size() const { return size_; }
  uint64_t dropped() const { return dropped_; }

 private:
  std::array<GpioEvent, kCapacity> events_{};
  size_t head_ = 0;  // oldest
  size_t size_ = 0;
  uint64_t dropped_ = 0;
};

}  // namespace scooter::drivers
