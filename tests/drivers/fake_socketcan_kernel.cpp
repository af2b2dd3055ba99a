// The fake kernel CAN socket layer (see fake_socketcan_kernel.hpp). Semantics follow
// net/can/raw.c: filter match (id & mask) == (can_id & mask), CAN_INV_FILTER, error frames
// only by the error mask, sk_err reported before queued data, drops counted per socket.
#include "fake_socketcan_kernel.hpp"

#include <linux/can/error.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/time.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace scooter::drivers::testing {

can_frame make_can_frame(canid_t id, std::vector<uint8_t> bytes) {
  can_frame f{};
  f.can_id = id;
  f.len = static_cast<uint8_t>(std::min<size_t>(bytes.size(), CAN_MAX_DLEN));
  if (f.len > 0) std::memcpy(f.data, bytes.data(), f.len);
  return f;
}

can_frame make_error_frame(canid_t classes, uint8_t data1) {
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | classes;
  f.len = CAN_ERR_DLC;
  f.data[1] = data1;
  return f;
}

void FakeSocketCanKernel::add_interface(const std::string& name, int index) {
  interfaces_[name] = Interface{index, true, {}, {}};
}

void FakeSocketCanKernel::remove_interface(const std::string& name) {
  const auto it = interfaces_.find(name);
  if (it == interfaces_.end()) return;
  for (auto& [fd, s] : sockets_) {
    if (s.ifindex == it->second.index) {
      s.pending_error = ENODEV;  // raw_notify(NETDEV_UNREGISTER)
      s.ifindex = 0;
    }
  }
  interfaces_.erase(it);
}

void FakeSocketCanKernel::set_link_down(const std::string& name) {
  Interface& interface = interfaces_.at(name);
  interface.up = false;
  for (auto& [fd, s] : sockets_) {
    if (s.ifindex == interface.index) s.pending_error = ENETDOWN;  // raw_notify(NETDEV_DOWN)
  }
}

void FakeSocketCanKernel::set_link_up(const std::string& name) {
  interfaces_.at(name).up = true;
}

void FakeSocketCanKernel::enqueue(Socket& s, const can_frame& frame) {
  if (s.rx.size() >= s.rx_capacity) {
    ++s.drops;  // sk_drops
    return;
  }
  s.rx.push_back({frame, monotonic_ns + realtime_offset_ns, s.drops});
}

void FakeSocketCanKernel::deliver(const std::string& interface, const can_frame& frame) {
  Interface& i = interfaces_.at(interface);
  for (auto& [fd, s] : sockets_) {
    if (!s.open || s.ifindex != i.index) continue;
    if ((frame.can_id & CAN_ERR_FLAG) != 0) {
      if ((frame.can_id & CAN_ERR_MASK & s.error_mask) != 0) enqueue(s, frame);
      continue;
    }
    const bool match = std::any_of(s.filters.begin(), s.filters.end(), [&](const can_filter& f) {
      const bool inverted = (f.can_id & CAN_INV_FILTER) != 0;
      const canid_t id = f.can_id & ~CAN_INV_FILTER;
      const bool equal = (frame.can_id & f.can_mask) == (id & f.can_mask);
      return inverted ? !equal : equal;
    });
    if (match) enqueue(s, frame);
  }
}

std::vector<can_frame> FakeSocketCanKernel::transmit(const std::string& interface) {
  Interface& i = interfaces_.at(interface);
  std::vector<can_frame> sent = i.tx;
  const std::vector<int> from = i.tx_from;
  i.tx.clear();
  i.tx_from.clear();
  for (size_t k = 0; k < sent.size(); ++k) {
    for (auto& [fd, s] : sockets_) {
      if (fd == from[k] || !s.open || s.ifindex != i.index) continue;
      const can_frame& frame = sent[k];
      const bool match = std::any_of(s.filters.begin(), s.filters.end(), [&](const can_filter& f) {
        return (frame.can_id & f.can_mask) == (f.can_id & f.can_mask);
      });
      if (match) enqueue(s, frame);
    }
  }
  return sent;
}

std::vector<int> FakeSocketCanKernel::open_sockets() const {
  std::vector<int> fds;
  for (const auto& [fd, s] : sockets_) {
    if (s.open) fds.push_back(fd);
  }
  return fds;
}

std::optional<int> FakeSocketCanKernel::injected(FakeCall call) {
  auto& queue = failures_[call];
  if (queue.empty()) return std::nullopt;
  const int error = queue.front();
  queue.pop_front();
  return -error;
}

FakeSocketCanKernel::Socket* FakeSocketCanKernel::find(int fd) {
  const auto it = sockets_.find(fd);
  return it == sockets_.end() || !it->second.open ? nullptr : &it->second;
}

FakeSocketCanKernel::Interface* FakeSocketCanKernel::by_index(int index) {
  for (auto& [name, i] : interfaces_) {
    if (i.index == index) return &i;
  }
  return nullptr;
}

int FakeSocketCanKernel::socket(int domain, int type, int protocol) {
  if (auto e = injected(FakeCall::kSocket)) return *e;
  if (domain != PF_CAN || !has_can) return -EAFNOSUPPORT;
  if ((type & 0xF) != SOCK_RAW || protocol != CAN_RAW) return -EPROTONOSUPPORT;
  Socket s;
  s.type = type;
  s.nonblocking = (type & SOCK_NONBLOCK) != 0;
  const int fd = next_fd_++;
  sockets_[fd] = s;
  return fd;
}

int FakeSocketCanKernel::ioctl(int fd, unsigned long request, void* arg) {
  if (auto e = injected(FakeCall::kIoctl)) return *e;
  if (find(fd) == nullptr) return -EBADF;
  if (request != SIOCGIFINDEX) return -ENOTTY;
  auto* request_data = static_cast<ifreq*>(arg);
  const std::string name(request_data->ifr_name, strnlen(request_data->ifr_name, IFNAMSIZ));
  const auto it = interfaces_.find(name);
  if (it == interfaces_.end()) return -ENODEV;
  request_data->ifr_ifindex = it->second.index;
  return 0;
}

int FakeSocketCanKernel::setsockopt(int fd, int level, int name, const void* value,
                                    socklen_t length) {
  if (auto e = injected(FakeCall::kSetsockopt)) return *e;
  Socket* s = find(fd);
  if (s == nullptr) return -EBADF;
  if (level == SOL_CAN_RAW && name == CAN_RAW_FILTER) {
    if (length % sizeof(can_filter) != 0) return -EINVAL;
    s->filters.resize(length / sizeof(can_filter));
    std::memcpy(s->filters.data(), value, length);
    return 0;
  }
  if (level == SOL_CAN_RAW && name == CAN_RAW_ERR_FILTER) {
    if (length != sizeof(can_err_mask_t)) return -EINVAL;
    std::memcpy(&s->error_mask, value, sizeof(can_err_mask_t));
    return 0;
  }
  if (level == SOL_SOCKET && (name == SO_TIMESTAMP || name == SO_RXQ_OVFL)) {
    if (length < sizeof(int)) return -EINVAL;
    int on = 0;
    std::memcpy(&on, value, sizeof(on));
    (name == SO_TIMESTAMP ? s->timestamps : s->rxq_ovfl) = on != 0;
    return 0;
  }
  return -ENOPROTOOPT;
}

int FakeSocketCanKernel::bind(int fd, const sockaddr* address, socklen_t length) {
  if (auto e = injected(FakeCall::kBind)) return *e;
  Socket* s = find(fd);
  if (s == nullptr) return -EBADF;
  if (length < sizeof(sockaddr_can)) return -EINVAL;
  sockaddr_can can{};
  std::memcpy(&can, address, sizeof(can));
  if (can.can_family != AF_CAN) return -EINVAL;
  if (by_index(can.can_ifindex) == nullptr) return -ENODEV;
  s->ifindex = can.can_ifindex;
  return 0;
}

ssize_t FakeSocketCanKernel::recvmsg(int fd, msghdr* message, int flags) {
  ++recvmsg_calls;
  if (auto e = injected(FakeCall::kRecvmsg)) return *e;
  Socket* s = find(fd);
  if (s == nullptr) return -EBADF;
  if (s->pending_error != 0) {
    const int error = s->pending_error;
    s->pending_error = 0;
    return -error;
  }
  if (s->rx.empty()) {
    if (!s->nonblocking && (flags & MSG_DONTWAIT) == 0) ++blocking_waits;
    return -EAGAIN;
  }
  const Socket::Queued q = s->rx.front();
  s->rx.pop_front();
  message->msg_flags = 0;
  size_t copied = 0;
  for (size_t i = 0; i < message->msg_iovlen && copied < sizeof(can_frame); ++i) {
    const size_t n = std::min(message->msg_iov[i].iov_len, sizeof(can_frame) - copied);
    std::memcpy(message->msg_iov[i].iov_base, reinterpret_cast<const char*>(&q.frame) + copied, n);
    copied += n;
  }
  if (copied < sizeof(can_frame)) message->msg_flags |= MSG_TRUNC;

  // Control messages as sock_recv_timestamp() and sock_recv_drops() add them.
  const size_t room = message->msg_control == nullptr ? 0 : message->msg_controllen;
  size_t used = 0;
  auto put = [&](int type, const void* data, size_t size) {
    if (used + CMSG_SPACE(size) > room) {
      message->msg_flags |= MSG_CTRUNC;
      return;
    }
    auto* c = reinterpret_cast<cmsghdr*>(static_cast<char*>(message->msg_control) + used);
    c->cmsg_level = SOL_SOCKET;
    c->cmsg_type = type;
    c->cmsg_len = CMSG_LEN(size);
    std::memcpy(CMSG_DATA(c), data, size);
    used += CMSG_SPACE(size);
  };
  if (s->timestamps) {
    timeval tv{};
    tv.tv_sec = q.realtime_ns / 1'000'000'000;
    tv.tv_usec = (q.realtime_ns % 1'000'000'000) / 1000;
    put(SCM_TIMESTAMP, &tv, sizeof(tv));
  }
  if (s->rxq_ovfl && q.drops_when_queued != 0) put(SO_RXQ_OVFL, &q.drops_when_queued, 4);
  message->msg_controllen = used;
  return static_cast<ssize_t>(sizeof(can_frame));
}

ssize_t FakeSocketCanKernel::write(int fd, const void* buffer, size_t length) {
  if (auto e = injected(FakeCall::kWrite)) return *e;
  Socket* s = find(fd);
  if (s == nullptr) return -EBADF;
  if (s->ifindex == 0) return -ENXIO;
  if (length != sizeof(can_frame)) return -EINVAL;
  Interface* i = by_index(s->ifindex);
  if (i == nullptr) return -ENODEV;
  if (!i->up) return -ENETDOWN;
  if (i->tx.size() >= tx_capacity) return -ENOBUFS;
  can_frame frame{};
  std::memcpy(&frame, buffer, sizeof(frame));
  i->tx.push_back(frame);
  i->tx_from.push_back(fd);
  return static_cast<ssize_t>(length);
}

int FakeSocketCanKernel::close(int fd) {
  if (auto e = injected(FakeCall::kClose)) return *e;
  Socket* s = find(fd);
  if (s == nullptr) return -EBADF;
  s->open = false;
  return 0;
}

int64_t FakeSocketCanKernel::clock_ns(clockid_t clock) {
  return clock == CLOCK_REALTIME ? monotonic_ns + realtime_offset_ns : monotonic_ns;
}

}  // namespace scooter::drivers::testing
