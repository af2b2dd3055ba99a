// The socketcan:IF backend: a CAN_RAW socket with kernel receive filters, error frames
// turned into the bus state, SO_TIMESTAMP receive times and SO_RXQ_OVFL drop counts.
// Reads are non-blocking and bounded per call; writes never block.
#pragma once

#include <linux/can.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/socketcan/socketcan_syscalls.hpp"
#include "rt/log.hpp"

namespace scooter::drivers::socketcan {

struct SocketCanOptions {
  std::string interface;         // e.g. "can0"
  std::vector<uint32_t> rx_ids;  // 11-bit IDs for the kernel filter; empty = all
  size_t max_messages_per_read = 64;
  int64_t reopen_min_ns = 100'000'000;
  int64_t reopen_max_ns = 2'000'000'000;
};

// The error classes we subscribe to with CAN_RAW_ERR_FILTER.
can_err_mask_t socketcan_error_mask();

class SocketCanBus final : public CanBus {
 public:
  // Opens and binds the socket. Throws std::runtime_error naming the interface, the call
  // that failed and why (no CAN in the kernel, no such interface, an ID that is not 11-bit).
  explicit SocketCanBus(SocketCanOptions options,
                        SocketCanSyscalls& sys = SocketCanSyscalls::kernel());
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  size_t read(std::span<CanFrame> out) override;
  bool write(const CanFrame& frame) override;
  BusState state() const override { return state_; }
  CanStats stats() const override { return stats_; }
  // Reopens the socket (with backoff) after the interface disappeared.
  void service(int64_t now_ns) override;

 private:
  // Returns the fd, or -errno with `error` saying which call failed and why.
  int open_socket(std::string& error);
  void lose_socket(int error, const char* call);
  void handle_error_frame(const can_frame& frame);
  void handle_rx_drops(uint32_t kernel_drops);
  void set_state(BusState state);
  int64_t now_ns() { return sys_.clock_ns(CLOCK_MONOTONIC); }

  SocketCanOptions options_;
  SocketCanSyscalls& sys_;
  std::vector<can_filter> filters_;  // built once: reopening does not allocate them
  int fd_ = -1;
  BusState state_ = BusState::kOk;
  CanStats stats_;
  uint32_t kernel_drops_ = 0;  // last SO_RXQ_OVFL value seen
  int64_t reopen_at_ns_ = 0;
  int64_t reopen_backoff_ns_ = 0;
  // Control-message space for SCM_TIMESTAMP and SO_RXQ_OVFL, preallocated.
  alignas(cmsghdr) std::array<char, 128> control_{};
  rt::RateLimiter tx_log_;
  rt::RateLimiter rx_log_;
  rt::RateLimiter state_log_;  // a flapping bus must not flood the log
};

}  // namespace scooter::drivers::socketcan
