// SocketCAN backend (see socketcan_bus.hpp). Error-frame semantics follow the kernel's
// include/uapi/linux/can/error.h and Documentation/networking/can.rst.
#include "drivers/socketcan/socketcan_bus.hpp"

#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/time.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "drivers/can_kernel_frame.hpp"

namespace scooter::drivers::socketcan {
namespace {

std::string errno_text(int error) {
  return std::strerror(error);
}

constexpr size_t kControlNeeded = CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(uint32_t));

}  // namespace

can_err_mask_t socketcan_error_mask() {
  return CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_TRX | CAN_ERR_ACK |
         CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;
}

SocketCanBus::SocketCanBus(SocketCanOptions options, SocketCanSyscalls& sys)
    : options_(std::move(options)), sys_(sys) {
  static_assert(kControlNeeded <= sizeof(control_));
  const std::string where = "socketcan:" + options_.interface;
  if (options_.interface.empty() || options_.interface.size() >= IFNAMSIZ) {
    throw std::runtime_error(where + ": expected an interface name of 1 to " +
                             std::to_string(IFNAMSIZ - 1) + " characters (e.g. socketcan:can0)");
  }
  for (const uint32_t id : options_.rx_ids) {
    if (id > CAN_SFF_MASK) {
      char text[16];
      std::snprintf(text, sizeof(text), "0x%X", id);
      throw std::runtime_error(where + ": receive ID " + text +
                               " is not an 11-bit CAN ID (expected 0x000..0x7FF)");
    }
  }
  // Exact match on 11-bit data frames: the ID bits, and EFF and RTR must be clear.
  for (const uint32_t id : options_.rx_ids) {
    filters_.push_back({id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
  }
  if (options_.max_messages_per_read == 0) {
    throw std::runtime_error(where + ": max_messages_per_read must be at least 1");
  }
  std::string error;
  fd_ = open_socket(error);
  if (fd_ < 0) throw std::runtime_error(where + ": " + error);
  reopen_backoff_ns_ = options_.reopen_min_ns;
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) sys_.close(fd_);
}

int SocketCanBus::open_socket(std::string& error) {
  const int fd = sys_.socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    error = "socket(PF_CAN, SOCK_RAW, CAN_RAW): " + errno_text(-fd);
    if (fd == -EAFNOSUPPORT || fd == -EPROTONOSUPPORT) {
      error += " (the kernel has no SocketCAN support: modprobe can can_raw)";
    }
    return fd;
  }
  auto fail = [&](int result, const std::string& what) {
    error = what + ": " + errno_text(-result);
    sys_.close(fd);
    return result;
  };

  ifreq request{};
  std::memcpy(request.ifr_name, options_.interface.data(), options_.interface.size());
  if (const int r = sys_.ioctl(fd, SIOCGIFINDEX, &request); r < 0) {
    if (r == -ENODEV) {
      return fail(r, "ioctl(SIOCGIFINDEX): no interface '" + options_.interface +
                         "' (check `ip -details link show`)");
    }
    return fail(r, "ioctl(SIOCGIFINDEX, " + options_.interface + ")");
  }

  if (!filters_.empty()) {
    const auto length = static_cast<socklen_t>(filters_.size() * sizeof(can_filter));
    if (const int r = sys_.setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters_.data(), length);
        r < 0) {
      return fail(r, "setsockopt(CAN_RAW_FILTER)");
    }
  }
  const can_err_mask_t error_mask = socketcan_error_mask();
  if (const int r =
          sys_.setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &error_mask, sizeof(error_mask));
      r < 0) {
    return fail(r, "setsockopt(CAN_RAW_ERR_FILTER)");
  }
  const int on = 1;
  if (const int r = sys_.setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof(on)); r < 0) {
    return fail(r, "setsockopt(SO_TIMESTAMP)");
  }
  if (const int r = sys_.setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on)); r < 0) {
    return fail(r, "setsockopt(SO_RXQ_OVFL)");
  }
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = request.ifr_ifindex;
  if (const int r = sys_.bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address));
      r < 0) {
    return fail(r, "bind(" + options_.interface + ")");
  }
  kernel_drops_ = 0;
  return fd;
}

void SocketCanBus::set_state(BusState state) {
  if (state == state_) return;
  if (auto count = state_log_.allow(now_ns())) {
    spdlog::warn("socketcan:{}: bus state {} -> {} ({} changes since last report)",
                 options_.interface, to_string(state_), to_string(state), *count);
  }
  state_ = state;
}

void SocketCanBus::lose_socket(int error, const char* call) {
  spdlog::error("socketcan:{}: {}: {}; reopening", options_.interface, call, errno_text(error));
  sys_.close(fd_);
  fd_ = -1;
  set_state(BusState::kDisconnected);
  reopen_backoff_ns_ = options_.reopen_min_ns;
  reopen_at_ns_ = now_ns() + reopen_backoff_ns_;
}

void SocketCanBus::service(int64_t now_ns) {
  if (fd_ >= 0 || now_ns < reopen_at_ns_) return;
  std::string error;
  const int fd = open_socket(error);
  if (fd < 0) {
    if (auto count = rx_log_.allow(now_ns)) {
      spdlog::warn("socketcan:{}: reopen failed: {} ({} attempts)", options_.interface, error,
                   *count);
    }
    reopen_backoff_ns_ = std::min(reopen_backoff_ns_ * 2, options_.reopen_max_ns);
    reopen_at_ns_ = now_ns + reopen_backoff_ns_;
    return;
  }
  fd_ = fd;
  ++stats_.reconnects;
  reopen_backoff_ns_ = options_.reopen_min_ns;
  spdlog::info("socketcan:{}: reopened", options_.interface);
  set_state(BusState::kOk);
}

void SocketCanBus::handle_rx_drops(uint32_t kernel_drops) {
  // SO_RXQ_OVFL carries the socket's cumulative drop counter (wraps at 2^32).
  stats_.rx_dropped += static_cast<uint32_t>(kernel_drops - kernel_drops_);
  kernel_drops_ = kernel_drops;
}

void SocketCanBus::handle_error_frame(const can_frame& frame) {
  ++stats_.bus_errors;
  const canid_t classes = frame.can_id & CAN_ERR_MASK;
  BusState state = state_;
  if ((classes & CAN_ERR_RESTARTED) != 0) state = BusState::kOk;
  if ((classes & CAN_ERR_CRTL) != 0) {
    const uint8_t status = frame.data[1];
    if ((status & CAN_ERR_CRTL_ACTIVE) != 0) state = BusState::kOk;
    if ((status & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0) {
      state = BusState::kErrorWarning;
    }
    if ((status & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0) {
      state = BusState::kErrorPassive;
    }
    if ((status & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) != 0) {
      ++stats_.rx_dropped;  // the controller's own buffer overflowed
    }
  }
  if ((classes & CAN_ERR_BUSOFF) != 0) state = BusState::kBusOff;
  set_state(state);
}

size_t SocketCanBus::read(std::span<CanFrame> out) {
  if (fd_ < 0) return 0;
  size_t count = 0;
  int64_t realtime_to_monotonic = 0;
  bool have_offset = false;
  for (size_t calls = 0; count < out.size() && calls < options_.max_messages_per_read; ++calls) {
    can_frame raw{};
    iovec io{&raw, sizeof(raw)};
    msghdr message{};
    message.msg_iov = &io;
    message.msg_iovlen = 1;
    message.msg_control = control_.data();
    message.msg_controllen = control_.size();
    const ssize_t n = sys_.recvmsg(fd_, &message, MSG_DONTWAIT);
    if (n == -EAGAIN) break;
    if (n == -EINTR) continue;
    if (n == -ENETDOWN) {
      set_state(BusState::kDisconnected);  // the socket stays bound; frames resume on link up
      break;
    }
    if (n < 0) {
      lose_socket(static_cast<int>(-n), "recvmsg");
      break;
    }
    int64_t stamp_ns = -1;
    for (cmsghdr* c = CMSG_FIRSTHDR(&message); c != nullptr; c = CMSG_NXTHDR(&message, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SCM_TIMESTAMP && c->cmsg_len >= CMSG_LEN(sizeof(timeval))) {
        timeval tv{};
        std::memcpy(&tv, CMSG_DATA(c), sizeof(tv));
        stamp_ns = static_cast<int64_t>(tv.tv_sec) * 1'000'000'000 + tv.tv_usec * 1000;
      } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(uint32_t))) {
        uint32_t drops = 0;
        std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
        handle_rx_drops(drops);
      }
    }
    if (static_cast<size_t>(n) != sizeof(can_frame) || (message.msg_flags & MSG_TRUNC) != 0) {
      ++stats_.malformed;
      continue;
    }
    if ((raw.can_id & CAN_ERR_FLAG) != 0) {
      handle_error_frame(raw);
      continue;
    }
    CanFrame& frame = out[count];
    if (!from_kernel_frame(raw, frame)) {
      ++stats_.malformed;  // our protocol is 11-bit data frames only
      if (auto seen = rx_log_.allow(now_ns())) {
        spdlog::warn("socketcan:{}: ignoring extended/remote/oversized frame 0x{:X} ({} such)",
                     options_.interface, raw.can_id, *seen);
      }
      continue;
    }
    if (stamp_ns >= 0 && !have_offset) {
      // SO_TIMESTAMP is CLOCK_REALTIME; the loop works on CLOCK_MONOTONIC.
      realtime_to_monotonic = sys_.clock_ns(CLOCK_MONOTONIC) - sys_.clock_ns(CLOCK_REALTIME);
      have_offset = true;
    }
    ++count;
    frame.timestamp_ns = stamp_ns >= 0 ? stamp_ns + realtime_to_monotonic : now_ns();
    ++stats_.rx_frames;
    if (state_ == BusState::kDisconnected) set_state(BusState::kOk);
  }
  return count;
}

bool SocketCanBus::write(const CanFrame& frame) {
  can_frame raw{};
  if (fd_ < 0 || !to_kernel_frame(frame, raw)) {
    ++stats_.tx_errors;
    return false;
  }
  const ssize_t n = sys_.write(fd_, &raw, sizeof(raw));
  if (n == static_cast<ssize_t>(sizeof(raw))) {
    ++stats_.tx_frames;
    return true;
  }
  if (n == -ENOBUFS || n == -EAGAIN) {
    ++stats_.tx_dropped;
    if (auto count = tx_log_.allow(now_ns())) {
      spdlog::warn("socketcan:{}: transmit queue full, frame 0x{:03X} dropped ({} dropped)",
                   options_.interface, frame.id, *count);
    }
    return false;
  }
  ++stats_.tx_errors;
  if (n == -ENODEV || n == -EBADF) {
    lose_socket(static_cast<int>(-n), "write");
  } else if (n == -ENETDOWN) {
    set_state(BusState::kDisconnected);
  } else if (auto count = tx_log_.allow(now_ns())) {
    spdlog::warn("socketcan:{}: write: {} ({} failures)", options_.interface,
                 n < 0 ? errno_text(static_cast<int>(-n)) : "short write", *count);
  }
  return false;
}

}  // namespace scooter::drivers::socketcan
