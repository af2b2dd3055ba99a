// The in-process CAN bus (`can.uri = "sim"`): a hub with several endpoints, each a CanBus,
// for lockstep simulation where the daemon and the simulated ECU run in one thread. A frame
// written on one endpoint is delivered to every other endpoint, like a real bus.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "drivers/can_bus.hpp"

namespace scooter::drivers {

class CanLoopbackHub;

// One node on the in-process bus. Not thread-safe: lockstep simulation is single-threaded.
class CanLoopbackEndpoint final : public CanBus {
 public:
  size_t read(std::span<CanFrame> out) override;
  bool write(const CanFrame& frame) override;
  BusState state() const override;
  CanStats stats() const override { return stats_; }

  // Frames waiting to be read.
  size_t pending() const { return count_; }

 private:
  friend class CanLoopbackHub;
  CanLoopbackEndpoint(CanLoopbackHub& hub, size_t capacity);
  void deliver(const CanFrame& frame);

  CanLoopbackHub& hub_;
  std::vector<CanFrame> ring_;  // allocated once; a full ring drops the newest frame
  size_t head_ = 0;
  size_t count_ = 0;
  CanStats stats_;
};

class CanLoopbackHub {
 public:
  // capacity: frames each endpoint can hold unread before it drops (counted as rx_dropped).
  explicit CanLoopbackHub(size_t capacity = 256) : capacity_(capacity) {}
  CanLoopbackHub(const CanLoopbackHub&) = delete;
  CanLoopbackHub& operator=(const CanLoopbackHub&) = delete;

  // Adds a node; the hub owns it and it lives as long as the hub.
  CanLoopbackEndpoint& add_endpoint();

  // Fault injection: a disconnected bus delivers nothing and refuses writes.
  void set_connected(bool connected) { connected_ = connected; }
  bool connected() const { return connected_; }

 private:
  friend class CanLoopbackEndpoint;
  void broadcast(const CanLoopbackEndpoint& from, const CanFrame& frame);

  size_t capacity_;
  bool connected_ = true;
  std::vector<std::unique_ptr<CanLoopbackEndpoint>> endpoints_;
};

}  // namespace scooter::drivers
