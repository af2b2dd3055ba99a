// Bounded first-in first-out hand-over between one producer thread and one consumer
// thread: a lock-free ring whose capacity is fixed (rounded up to a power of two) at
// construction. Push and pop never allocate or block; a full queue refuses the push.
#pragma once

#include <atomic>
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

namespace scooter::rt {

// T must be default-constructible and move-assignable (the slots exist from the start).
template <typename T>
class SpscQueue {
 public:
  explicit SpscQueue(size_t min_capacity)
      : capacity_(round_up(min_capacity)),
        mask_(capacity_ - 1),
        slots_(std::make_unique<T[]>(capacity_)) {}

  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  size_t capacity() const { return capacity_; }

  // Producer. False when the queue is full (the value is not taken).
  bool try_push(const T& value) {
    return emplace_slot([&](T& slot) { slot = value; });
  }
  bool try_push(T&& value) {
    return emplace_slot([&](T& slot) { slot = std::move(value); });
  }

  // Consumer. False when the queue is empty (out untouched).
  bool try_pop(T& out) {
    const size_t head = head_.load(std::memory_order_relaxed);
    if (head == cached_tail_) {
      cached_tail_ = tail_.load(std::memory_order_acquire);
      if (head == cached_tail_) return false;
    }
    out = std::move(slots_[head & mask_]);
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Either side; exact only when the other side is idle.
  size_t size_approx() const {
    return tail_.load(std::memory_order_acquire) - head_.load(std::memory_order_acquire);
  }

 private:
  static size_t round_up(size_t n) {
    if (n == 0 || n > (size_t{1} << 30)) {
      throw std::invalid_argument("SpscQueue: capacity must be 1.." +
                                  std::to_string(size_t{1} << 30) + ", got " + std::to_string(n));
    }
    size_t capacity = 1;
    while (capacity < n) capacity <<= 1;
    return capacity;
  }

  template <typename Fill>
  bool emplace_slot(Fill&& fill) {
    const size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail - cached_head_ == capacity_) {
      cached_head_ = head_.load(std::memory_order_acquire);
      if (tail - cached_head_ == capacity_) return false;
    }
    fill(slots_[tail & mask_]);
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  const size_t capacity_;
  const size_t mask_;
  std::unique_ptr<T[]> slots_;
  // Indices grow without bound (size_t wraps consistently); each side caches the
  // other's index to touch the shared cache line only when it must.
  alignas(64) std::atomic<size_t> head_{0};  // next slot to pop (consumer writes)
  size_t cached_tail_ = 0;                   // consumer's copy of tail_
  alignas(64) std::atomic<size_t> tail_{0};  // next slot to push (producer writes)
  size_t cached_head_ = 0;                   // producer's copy of head_
};

}  // namespace scooter::rt
