// Mock CAN bus client (see can_unix.hpp).
#include "drivers/mock/can_unix.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <utility>

#include "drivers/can_kernel_frame.hpp"

namespace scooter::drivers::mock {

UnixCanBus::UnixCanBus(UnixCanOptions options) : options_(std::move(options)) {
  sockaddr_un address{};
  if (options_.path.empty() || options_.path.size() >= sizeof(address.sun_path)) {
    throw std::runtime_error("unix:" + options_.path + ": expected a socket path of 1 to " +
                             std::to_string(sizeof(address.sun_path) - 1) + " characters");
  }
  if (options_.max_messages_per_read == 0) {
    throw std::runtime_error("unix:" + options_.path + ": max_messages_per_read must be >= 1");
  }
  backoff_ns_ = options_.reconnect_min_ns;
  if (!connect_now()) {
    spdlog::warn("unix:{}: no CAN broker yet ({}); will keep trying", options_.path,
                 std::strerror(errno));
    retry_at_ns_ = monotonic_ns() + backoff_ns_;
  }
}

UnixCanBus::~UnixCanBus() {
  if (fd_ >= 0) close(fd_);
}

int64_t UnixCanBus::monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool UnixCanBus::connect_now() {
  const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::memcpy(address.sun_path, options_.path.data(), options_.path.size());
  // A non-blocking connect on AF_UNIX completes at once or fails (EAGAIN: backlog full).
  if (connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    const int error = errno;
    close(fd);
    errno = error;
    return false;
  }
  const int on = 1;
  setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof(on));
  fd_ = fd;
  if (ever_connected_) ++stats_.reconnects;
  ever_connected_ = true;
  backoff_ns_ = options_.reconnect_min_ns;
  return true;
}

void UnixCanBus::disconnect(const char* why) {
  if (fd_ < 0) return;
  spdlog::warn("unix:{}: lost the CAN broker ({}); reconnecting", options_.path, why);
  close(fd_);
  fd_ = -1;
  backoff_ns_ = options_.reconnect_min_ns;
  retry_at_ns_ = monotonic_ns() + backoff_ns_;
}

void UnixCanBus::service(int64_t now_ns) {
  if (fd_ >= 0) {
    pollfd p{fd_, POLLIN, 0};
    // The broker is gone (noticed here even by a client that only writes); frames still
    // queued from it are stale by now.
    if (poll(&p, 1, 0) > 0 && (p.revents & (POLLHUP | POLLERR)) != 0) disconnect("hang-up");
    return;
  }
  if (now_ns < retry_at_ns_) return;
  if (connect_now()) {
    spdlog::info("unix:{}: connected to the CAN broker", options_.path);
    return;
  }
  backoff_ns_ = std::min(backoff_ns_ * 2, options_.reconnect_max_ns);
  retry_at_ns_ = now_ns + backoff_ns_;
}

bool UnixCanBus::wanted(uint32_t id) const {
  return options_.rx_ids.empty() ||
         std::find(options_.rx_ids.begin(), options_.rx_ids.end(), id) != options_.rx_ids.end();
}

size_t UnixCanBus::read(std::span<CanFrame> out) {
  size_t count = 0;
  int64_t realtime_to_monotonic = 0;
  bool have_offset = false;
  for (size_t calls = 0; fd_ >= 0 && count < out.size() && calls < options_.max_messages_per_read;
       ++calls) {
    can_frame raw{};
    iovec io{&raw, sizeof(raw)};
    msghdr message{};
    message.msg_iov = &io;
    message.msg_iovlen = 1;
    message.msg_control = control_.data();
    message.msg_controllen = control_.size();
    const ssize_t n = recvmsg(fd_, &message, MSG_DONTWAIT | MSG_TRUNC);
    if (n < 0) {
      if (errno == EAGAIN) break;
      if (errno == EINTR) continue;
      disconnect(std::strerror(errno));
      break;
    }
    if (n == 0 && message.msg_controllen == 0) {
      disconnect("end of stream");  // every real message carries its timestamp
      break;
    }
    int64_t stamp_ns = -1;
    for (cmsghdr* c = CMSG_FIRSTHDR(&message); c != nullptr; c = CMSG_NXTHDR(&message, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMP &&
          c->cmsg_len >= CMSG_LEN(sizeof(timeval))) {
        timeval tv{};
        std::memcpy(&tv, CMSG_DATA(c), sizeof(tv));
        stamp_ns = static_cast<int64_t>(tv.tv_sec) * 1'000'000'000 + tv.tv_usec * 1000;
      }
    }
    CanFrame& frame = out[count];
    if (n != static_cast<ssize_t>(sizeof(can_frame)) || !from_kernel_frame(raw, frame)) {
      ++stats_.malformed;
      if (auto seen = log_.allow(monotonic_ns())) {
        spdlog::warn("unix:{}: discarded a malformed {}-byte message ({} such)", options_.path, n,
                     *seen);
      }
      continue;
    }
    if (!wanted(frame.id)) continue;
    if (stamp_ns >= 0 && !have_offset) {
      timespec mono{};
      timespec real{};
      clock_gettime(CLOCK_MONOTONIC, &mono);
      clock_gettime(CLOCK_REALTIME, &real);
      realtime_to_monotonic = (static_cast<int64_t>(mono.tv_sec) - real.tv_sec) * 1'000'000'000 +
                              (mono.tv_nsec - real.tv_nsec);
      have_offset = true;
    }
    frame.timestamp_ns = stamp_ns >= 0 ? stamp_ns + realtime_to_monotonic : monotonic_ns();
    ++count;
    ++stats_.rx_frames;
  }
  return count;
}

bool UnixCanBus::write(const CanFrame& frame) {
  can_frame raw{};
  if (fd_ < 0 || !to_kernel_frame(frame, raw)) {
    ++stats_.tx_errors;
    return false;
  }
  const ssize_t n = send(fd_, &raw, sizeof(raw), MSG_DONTWAIT | MSG_NOSIGNAL);
  if (n == static_cast<ssize_t>(sizeof(raw))) {
    ++stats_.tx_frames;
    return true;
  }
  if (n < 0 && (errno == EAGAIN || errno == ENOBUFS)) {
    ++stats_.tx_dropped;
    return false;
  }
  ++stats_.tx_errors;
  disconnect(n < 0 ? std::strerror(errno) : "short write");
  return false;
}

}  // namespace scooter::drivers::mock
