// A fake kernel CAN_RAW socket layer behind the SocketCAN seam. It keeps real state —
// interfaces, bound sockets, receive filters applied to what it delivers, an rx queue with
// a drop counter reported through SO_RXQ_OVFL, SO_TIMESTAMP control messages, a tx queue
// that answers ENOBUFS when full — and injects faults (failing calls, link down, removal).
#pragma once

#include <linux/can.h>
#include <linux/can/raw.h>

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "drivers/socketcan/socketcan_syscalls.hpp"

namespace scooter::drivers::testing {

enum class FakeCall { kSocket, kIoctl, kSetsockopt, kBind, kRecvmsg, kWrite, kClose };

class FakeSocketCanKernel final : public socketcan::SocketCanSyscalls {
 public:
  struct Socket {
    int type = 0;
    bool nonblocking = false;
    int ifindex = 0;                          // 0 = not bound
    std::vector<can_filter> filters{{0, 0}};  // the kernel's default: everything
    can_err_mask_t error_mask = 0;
    bool timestamps = false;
    bool rxq_ovfl = false;
    struct Queued {
      can_frame frame;
      int64_t realtime_ns;
      uint32_t drops_when_queued;
    };
    std::deque<Queued> rx;
    size_t rx_capacity = 64;
    uint32_t drops = 0;
    int pending_error = 0;  // sk_err: returned once by the next recvmsg
    bool open = true;
  };

  bool has_can = true;  // false: socket(PF_CAN) fails like a kernel without CAN
  size_t tx_capacity = 16;
  int64_t monotonic_ns = 1'000'000'000;
  int64_t realtime_offset_ns = 1'700'000'000'000'000'000;  // REALTIME = MONOTONIC + offset

  void add_interface(const std::string& name, int index);
  void remove_interface(const std::string& name);  // bound sockets get ENODEV
  void set_link_down(const std::string& name);     // bound sockets get ENETDOWN
  void set_link_up(const std::string& name);

  // Delivers a frame arriving on an interface to every socket bound there whose filters
  // (or error mask, for error frames) accept it, stamped with the current REALTIME.
  void deliver(const std::string& interface, const can_frame& frame);
  // Sends what the sockets have queued: out onto the wire (returned) and looped back to
  // the other sockets on the same interface, as the kernel does by default.
  std::vector<can_frame> transmit(const std::string& interface);

  void fail_next(FakeCall call, int error) { failures_[call].push_back(error); }

  Socket& socket_state(int fd) { return sockets_.at(fd); }
  std::vector<int> open_sockets() const;
  size_t recvmsg_calls = 0;
  size_t blocking_waits = 0;  // a blocking socket read while empty: a real kernel would hang

  int socket(int domain, int type, int protocol) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  int setsockopt(int fd, int level, int name, const void* value, socklen_t length) override;
  int bind(int fd, const sockaddr* address, socklen_t length) override;
  ssize_t recvmsg(int fd, msghdr* message, int flags) override;
  ssize_t write(int fd, const void* buffer, size_t length) override;
  int close(int fd) override;
  int64_t clock_ns(clockid_t clock) override;

 private:
  struct Interface {
    int index = 0;
    bool up = true;
    std::vector<can_frame> tx;  // queued for transmission, from all sockets
    std::vector<int> tx_from;
  };
  std::optional<int> injected(FakeCall call);
  Socket* find(int fd);
  Interface* by_index(int index);
  void enqueue(Socket& s, const can_frame& frame);

  std::map<std::string, Interface> interfaces_;
  std::map<int, Socket> sockets_;
  std::map<FakeCall, std::deque<int>> failures_;
  int next_fd_ = 100;
};

// A CAN frame with the given ID and bytes.
can_frame make_can_frame(canid_t id, std::vector<uint8_t> bytes);
// An error frame of the given classes (CAN_ERR_*) with data bytes.
can_frame make_error_frame(canid_t classes, uint8_t data1 = 0);

}  // namespace scooter::drivers::testing
