// The unix:PATH backend: a client of the mock CAN bus broker (can_broker.hpp). Each
// SOCK_SEQPACKET message is one 16-byte struct can_frame. Non-blocking; the broker's
// loss is BusState::kDisconnected, and service() reconnects with a backoff.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "drivers/can_bus.hpp"
#include "rt/log.hpp"

namespace scooter::drivers::mock {

struct UnixCanOptions {
  std::string path;              // the broker's socket
  std::vector<uint32_t> rx_ids;  // software filter like socketcan's; empty = all
  size_t max_messages_per_read = 64;
  int64_t reconnect_min_ns = 100'000'000;
  int64_t reconnect_max_ns = 2'000'000'000;
};

class UnixCanBus final : public CanBus {
 public:
  // Tries to connect at once; a broker that is not there yet is kDisconnected, not an
  // error. Throws std::runtime_error for a path that cannot be a socket address.
  explicit UnixCanBus(UnixCanOptions options);
  ~UnixCanBus() override;
  UnixCanBus(const UnixCanBus&) = delete;
  UnixCanBus& operator=(const UnixCanBus&) = delete;

  size_t read(std::span<CanFrame> out) override;
  bool write(const CanFrame& frame) override;
  BusState state() const override { return fd_ >= 0 ? BusState::kOk : BusState::kDisconnected; }
  CanStats stats() const override { return stats_; }
  // Notices a broker that went away and reconnects when the backoff has expired.
  void service(int64_t now_ns) override;

 private:
  bool connect_now();
  void disconnect(const char* why);
  bool wanted(uint32_t id) const;
  static int64_t monotonic_ns();

  UnixCanOptions options_;
  int fd_ = -1;
  bool ever_connected_ = false;
  CanStats stats_;
  int64_t retry_at_ns_ = 0;
  int64_t backoff_ns_ = 0;
  alignas(8) std::array<char, 64> control_{};
  rt::RateLimiter log_;
};

}  // namespace scooter::drivers::mock
