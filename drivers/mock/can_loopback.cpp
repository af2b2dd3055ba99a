// In-process CAN hub for lockstep simulation (see can_loopback.hpp).
#include "drivers/mock/can_loopback.hpp"

namespace scooter::drivers {

CanLoopbackEndpoint::CanLoopbackEndpoint(CanLoopbackHub& hub, size_t capacity)
    : hub_(hub), ring_(capacity) {}

size_t CanLoopbackEndpoint::read(std::span<CanFrame> out) {
  size_t n = 0;
  while (n < out.size() && count_ > 0) {
    out[n++] = ring_[head_];
    head_ = (head_ + 1) % ring_.size();
    --count_;
  }
  stats_.rx_frames += n;
  return n;
}

bool CanLoopbackEndpoint::write(const CanFrame& frame) {
  if (!hub_.connected_ || frame.dlc > 8) {
    ++stats_.tx_errors;
    return false;
  }
  ++stats_.tx_frames;
  hub_.broadcast(*this, frame);
  return true;
}

BusState CanLoopbackEndpoint::state() const {
  return hub_.connected_ ? BusState::kOk : BusState::kDisconnected;
}

void CanLoopbackEndpoint::deliver(const CanFrame& frame) {
  if (count_ == ring_.size()) {
    ++stats_.rx_dropped;
    return;
  }
  ring_[(head_ + count_) % ring_.size()] = frame;
  ++count_;
}

CanLoopbackEndpoint& CanLoopbackHub::add_endpoint() {
  endpoints_.push_back(
      std::unique_ptr<CanLoopbackEndpoint>(new CanLoopbackEndpoint(*this, capacity_)));
  return *endpoints_.back();
}

void CanLoopbackHub::broadcast(const CanLoopbackEndpoint& from, const CanFrame& frame) {
  for (auto& endpoint : endpoints_) {
    if (endpoint.get() != &from) endpoint->deliver(frame);
  }
}

}  // namespace scooter::drivers
