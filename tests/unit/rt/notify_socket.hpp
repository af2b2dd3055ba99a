// Test helper: a NOTIFY_SOCKET of our own (AF_UNIX datagram) to receive what the code
// under test sends to "systemd", either read on demand or drained by a thread the way
// systemd keeps draining its own.
#pragma once

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace scooter::rt::testing {

class NotifySocket {
 public:
  enum class Mode { kOnDemand, kBackgroundReader };

  // Binds a fresh socket and points NOTIFY_SOCKET at it; WATCHDOG_USEC is set when
  // watchdog_usec > 0 and removed otherwise.
  explicit NotifySocket(long watchdog_usec, Mode mode = Mode::kOnDemand) {
    static int counter = 0;
    path_ = "/tmp/scooter_notify_" + std::to_string(getpid()) + "_" + std::to_string(counter++);
    unlink(path_.c_str());
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("socket: " + std::string(std::strerror(errno)));
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path_.c_str(), sizeof(addr.sun_path) - 1);
    if (bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
      throw std::runtime_error("bind " + path_ + ": " + std::strerror(errno));
    }
    setenv("NOTIFY_SOCKET", path_.c_str(), 1);
    unsetenv("WATCHDOG_PID");
    if (watchdog_usec > 0) {
      setenv("WATCHDOG_USEC", std::to_string(watchdog_usec).c_str(), 1);
    } else {
      unsetenv("WATCHDOG_USEC");
    }
    if (mode == Mode::kBackgroundReader) {
      reader_ = std::thread([this] {
        while (!stop_.load()) {
          pollfd p{fd_, POLLIN, 0};
          if (poll(&p, 1, 20) > 0) {
            auto messages = receive_waiting();
            std::lock_guard lock(mutex_);
            collected_.insert(collected_.end(), messages.begin(), messages.end());
          }
        }
      });
    }
  }
  ~NotifySocket() {
    stop_.store(true);
    if (reader_.joinable()) reader_.join();
    unsetenv("NOTIFY_SOCKET");
    unsetenv("WATCHDOG_USEC");
    close(fd_);
    unlink(path_.c_str());
  }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  // Every message received so far, in arrival order.
  std::vector<std::string> drain() {
    auto messages = receive_waiting();
    std::lock_guard lock(mutex_);
    collected_.insert(collected_.end(), messages.begin(), messages.end());
    return std::exchange(collected_, {});
  }

 private:
  std::vector<std::string> receive_waiting() {
    std::vector<std::string> messages;
    char buffer[512];
    while (true) {
      const ssize_t n = recv(fd_, buffer, sizeof(buffer), MSG_DONTWAIT);
      if (n < 0) break;
      messages.emplace_back(buffer, static_cast<size_t>(n));
    }
    return messages;
  }

  std::string path_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<std::string> collected_;
  std::thread reader_;
};

}  // namespace scooter::rt::testing
