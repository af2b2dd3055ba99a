// Latest-value hand-over between one producer thread and one consumer thread: a
// lock-free, wait-free triple buffer. The producer never waits for the consumer and the
// consumer always sees the newest complete value; values in between may be overwritten.
#pragma once

#include <atomic>
#include <cstdint>
#include <new>

namespace scooter::rt {

// T is copied or written in place; nothing is allocated after construction.
// Exactly one thread may call the producer functions and one the consumer functions.
template <typename T>
class TripleBuffer {
 public:
  TripleBuffer() = default;
  explicit TripleBuffer(const T& initial) : slots_{{initial}, {initial}, {initial}} {}

  // Producer: fill write_buffer() (it keeps whatever was there two publishes ago),
  // then publish() to hand it over.
  T& write_buffer() { return slots_[back_].value; }
  void publish() {
    back_ = static_cast<uint8_t>(
        state_.exchange(static_cast<uint8_t>(back_ | kFresh), std::memory_order_acq_rel) &
        kIndexMask);
  }
  void write(const T& value) {
    write_buffer() = value;
    publish();
  }

  // Consumer: update() takes the newest published value if there is one it has not
  // seen (true) and read() returns the value taken last (the initial one before any).
  bool update() {
    if ((state_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    front_ = static_cast<uint8_t>(state_.exchange(front_, std::memory_order_acq_rel) & kIndexMask);
    return true;
  }
  const T& read() const { return slots_[front_].value; }
  // update() and copy out; false (out untouched) when nothing new was published.
  bool try_read(T& out) {
    if (!update()) return false;
    out = read();
    return true;
  }

 private:
  static constexpr uint8_t kIndexMask = 0x3;
  static constexpr uint8_t kFresh = 0x4;

  struct alignas(64) Slot {
    T value{};
  };

  Slot slots_[3];
  alignas(64) std::atomic<uint8_t> state_{1};  // index of the middle slot | kFresh
  alignas(64) uint8_t back_ = 0;               // producer's slot
  alignas(64) uint8_t front_ = 2;              // consumer's slot
};

}  // namespace scooter::rt
