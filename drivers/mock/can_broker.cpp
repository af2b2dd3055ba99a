// The mock CAN bus broker (see can_broker.hpp). One poll loop: accept, read each client's
// messages, forward the well-formed ones to everyone else without blocking.
#include "drivers/mock/can_broker.hpp"

#include <linux/can.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <utility>
#include <vector>

#include "rt/log.hpp"

namespace scooter::drivers::mock {
namespace {

// Messages taken from one client per wake-up, so one flooding client cannot starve others.
constexpr int kMessagesPerClientPerRound = 64;

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::runtime_error broker_error(const std::string& path, const std::string& what) {
  return std::runtime_error("CAN broker at '" + path + "': " + what);
}

sockaddr_un unix_address(const std::string& path) {
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::memcpy(address.sun_path, path.data(), path.size());
  return address;
}

}  // namespace

CanBroker::CanBroker(std::string path) : path_(std::move(path)) {
  sockaddr_un address{};
  if (path_.empty() || path_.size() >= sizeof(address.sun_path)) {
    throw broker_error(path_, "expected a socket path of 1 to " +
                                  std::to_string(sizeof(address.sun_path) - 1) + " characters");
  }
  address = unix_address(path_);

  struct stat st {};
  if (lstat(path_.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) throw broker_error(path_, "exists and is not a socket");
    const int probe = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
    const bool alive = probe >= 0 && connect(probe, reinterpret_cast<const sockaddr*>(&address),
                                             sizeof(address)) == 0;
    if (probe >= 0) close(probe);
    if (alive) throw broker_error(path_, "another broker is already listening there");
    unlink(path_.c_str());  // stale socket of a broker that is gone
  }

  listen_fd_ = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw broker_error(path_, std::string("socket: ") + std::strerror(errno));
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0 ||
      listen(listen_fd_, 16) != 0) {
    const int error = errno;
    close(listen_fd_);
    throw broker_error(path_, std::string("bind/listen: ") + std::strerror(error));
  }
  if (stat(path_.c_str(), &st) == 0) {
    socket_dev_ = st.st_dev;
    socket_ino_ = st.st_ino;
  }
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    const int error = errno;
    close(listen_fd_);
    unlink(path_.c_str());
    throw broker_error(path_, std::string("eventfd: ") + std::strerror(error));
  }
}

CanBroker::~CanBroker() {
  stop();
  close(wake_fd_);
  close(listen_fd_);
  // Remove the socket file only if it is still ours (a successor may have replaced it).
  struct stat st {};
  if (stat(path_.c_str(), &st) == 0 && st.st_dev == socket_dev_ && st.st_ino == socket_ino_) {
    unlink(path_.c_str());
  }
}

void CanBroker::start() {
  if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
}

void CanBroker::stop() {
  if (!thread_.joinable()) return;
  const uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof(one));
  thread_.join();
  uint64_t count = 0;
  [[maybe_unused]] const ssize_t r = ::read(wake_fd_, &count, sizeof(count));  // re-arm
}

CanBrokerStats CanBroker::stats() const {
  CanBrokerStats s;
  s.clients_accepted = accepted_.load();
  s.clients_refused = refused_.load();
  s.clients_connected = connected_.load();
  s.frames_received = received_.load();
  s.frames_forwarded = forwarded_.load();
  s.malformed = malformed_.load();
  s.dropped = dropped_.load();
  return s;
}

void CanBroker::run() {
  rt::RateLimiter malformed_log;
  std::vector<int> clients;
  std::vector<pollfd> fds;
  std::vector<int> closing;
  auto drop_client = [&](int fd) {
    if (std::find(closing.begin(), closing.end(), fd) == closing.end()) closing.push_back(fd);
  };

  for (;;) {
    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    for (const int fd : clients) fds.push_back({fd, POLLIN, 0});
    if (poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      spdlog::error("CAN broker at '{}': poll: {}", path_, std::strerror(errno));
      break;
    }
    if ((fds[0].revents & POLLIN) != 0) break;

    if ((fds[1].revents & POLLIN) != 0) {
      for (;;) {
        const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd < 0) break;
        if (clients.size() >= kMaxClients) {
          close(fd);
          refused_.fetch_add(1);
          spdlog::warn("CAN broker at '{}': refused a client (already {})", path_, kMaxClients);
          continue;
        }
        // With receive timestamps on, every message (even an empty one) carries a control
        // message and the end of the stream does not: that tells them apart.
        const int on = 1;
        setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof(on));
        clients.push_back(fd);
        accepted_.fetch_add(1);
        connected_.store(clients.size());
      }
    }

    for (size_t i = 2; i < fds.size(); ++i) {
      if (fds[i].revents == 0) continue;
      const int from = fds[i].fd;
      for (int m = 0; m < kMessagesPerClientPerRound; ++m) {
        std::array<uint8_t, 64> buffer{};
        alignas(cmsghdr) std::array<char, 64> control{};
        iovec io{buffer.data(), buffer.size()};
        msghdr message{};
        message.msg_iov = &io;
        message.msg_iovlen = 1;
        message.msg_control = control.data();
        message.msg_controllen = control.size();
        const ssize_t n = recvmsg(from, &message, MSG_DONTWAIT | MSG_TRUNC);
        if (n < 0) {
          if (errno != EAGAIN && errno != EINTR) drop_client(from);
          break;
        }
        if (n == 0 && message.msg_controllen == 0) {
          drop_client(from);  // the client closed its end
          break;
        }
        if (n != static_cast<ssize_t>(sizeof(can_frame))) {
          malformed_.fetch_add(1);
          if (auto count = malformed_log.allow(monotonic_ns())) {
            spdlog::warn("CAN broker at '{}': dropped a {}-byte message (expected {}; {} such)",
                         path_, n, sizeof(can_frame), *count);
          }
          continue;
        }
        received_.fetch_add(1);
        for (const int to : clients) {
          if (to == from) continue;
          const ssize_t sent =
              send(to, buffer.data(), sizeof(can_frame), MSG_DONTWAIT | MSG_NOSIGNAL);
          if (sent == static_cast<ssize_t>(sizeof(can_frame))) {
            forwarded_.fetch_add(1);
          } else if (sent < 0 && (errno == EAGAIN)) {
            dropped_.fetch_add(1);  // that client is not reading: never wait for it
          } else {
            drop_client(to);
          }
        }
      }
    }

    for (const int fd : closing) {
      close(fd);
      clients.erase(std::remove(clients.begin(), clients.end(), fd), clients.end());
    }
    closing.clear();
    connected_.store(clients.size());
  }

  for (const int fd : clients) close(fd);
  connected_.store(0);
}

}  // namespace scooter::drivers::mock
