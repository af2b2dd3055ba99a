// Software debounce and the pending-event ring shared by the gpiod and mock backends.
#include "drivers/gpio_debounce.hpp"

#include <algorithm>

namespace scooter::drivers {

Debouncer::Debouncer(int64_t debounce_ns, bool initial_level, int64_t now_ns)
    : debounce_ns_(std::max<int64_t>(debounce_ns, 0)),
      level_(initial_level),
      raw_(initial_level),
      raw_since_ns_(now_ns) {}

std::optional<SettledLevel> Debouncer::feed(bool level, int64_t t_ns) {
  t_ns = std::max(t_ns, raw_since_ns_);
  std::optional<SettledLevel> settled = settle(t_ns);
  if (level != raw_) {
    raw_ = level;
    raw_since_ns_ = t_ns;
  }
  return settled;
}

std::optional<SettledLevel> Debouncer::settle(int64_t now_ns) {
  if (raw_ == level_ || now_ns - raw_since_ns_ < debounce_ns_) return std::nullopt;
  level_ = raw_;
  return SettledLevel{level_, raw_since_ns_};
}

void GpioEventQueue::push(const GpioEvent& event) {
  if (size_ == kCapacity) {
    head_ = (head_ + 1) % kCapacity;
    --size_;
    ++dropped_;
  }
  events_[(head_ + size_) % kCapacity] = event;
  ++size_;
}

size_t GpioEventQueue::pop(std::span<GpioEvent> out) {
  const size_t n = std::min(out.size(), size_);
  for (size_t i = 0; i < n; ++i) {
    out[i] = events_[head_];
    head_ = (head_ + 1) % kCapacity;
  }
  size_ -= n;
  return n;
}

}  // namespace scooter::drivers
