// systemd notification and the watchdog pinger (see sd_notify.hpp).
#include "rt/sd_notify.hpp"

#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <cstring>

namespace scooter::rt {

SystemdNotifier::SystemdNotifier() {
  const char* socket_path = std::getenv("NOTIFY_SOCKET");  // NOLINT(concurrency-mt-unsafe)
  enabled_ = socket_path != nullptr;
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_interval_ns_ = static_cast<int64_t>(usec) * 1000;
  if (!enabled_) return;
  // sd_notify(3): NOTIFY_SOCKET is a path, or an abstract name when it starts with '@'.
  const size_t length = std::strlen(socket_path);
  if (length == 0 || length >= sizeof(address_.sun_path)) return;  // watchdog() then fails
  address_.sun_family = AF_UNIX;
  std::memcpy(address_.sun_path, socket_path, length);
  if (socket_path[0] == '@') address_.sun_path[0] = '\0';
  address_length_ = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + length +
                                           (socket_path[0] == '@' ? 0 : 1));
  watchdog_fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
}

SystemdNotifier::~SystemdNotifier() {
  if (watchdog_fd_ >= 0) close(watchdog_fd_);
}

int SystemdNotifier::ready() {
  return enabled_ ? sd_notify(0, "READY=1") : 0;
}
int SystemdNotifier::stopping() {
  return enabled_ ? sd_notify(0, "STOPPING=1") : 0;
}
int SystemdNotifier::reloading() {
  return enabled_ ? sd_notify(0, "RELOADING=1") : 0;
}

int SystemdNotifier::watchdog() {
  if (!enabled_) return 0;
  if (watchdog_fd_ < 0) return -EBADF;
  constexpr char kMessage[] = "WATCHDOG=1";
  const ssize_t sent =
      sendto(watchdog_fd_, kMessage, sizeof(kMessage) - 1, MSG_DONTWAIT | MSG_NOSIGNAL,
             reinterpret_cast<const sockaddr*>(&address_), address_length_);
  return sent < 0 ? -errno : 1;
}

int SystemdNotifier::status(std::string_view text) {
  if (!enabled_) return 0;
  constexpr std::string_view kKey = "STATUS=";
  char message[kKey.size() + 201] = {};
  std::memcpy(message, kKey.data(), kKey.size());
  const size_t n = std::min<size_t>(text.size(), 200);
  std::memcpy(message + kKey.size(), text.data(), n);
  // A newline would start another assignment: keep the status one line.
  std::replace(message + kKey.size(), message + kKey.size() + n, '\n', ' ');
  return sd_notify(0, message);
}

bool WatchdogPinger::on_cycle(int64_t now_ns, bool healthy) {
  if (interval_ns_ <= 0 || now_ns < next_ping_ns_) return false;
  if (!healthy) {
    ++withheld_;
    return false;
  }
  if (notifier_->watchdog() < 0) ++failures_;
  ++pings_;
  next_ping_ns_ = now_ns + interval_ns_ / 2;
  return true;
}

}  // namespace scooter::rt
