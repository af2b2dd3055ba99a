// systemd notification and the watchdog pinger (see sd_notify.hpp).
#include "rt/sd_notify.hpp"

#include <systemd/sd-daemon.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

namespace scooter::rt {

SystemdNotifier::SystemdNotifier() {
  enabled_ = std::getenv("NOTIFY_SOCKET") != nullptr;  // NOLINT(concurrency-mt-unsafe)
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_interval_ns_ = static_cast<int64_t>(usec) * 1000;
}

int SystemdNotifier::ready() { return enabled_ ? sd_notify(0, "READY=1") : 0; }
int SystemdNotifier::stopping() { return enabled_ ? sd_notify(0, "STOPPING=1") : 0; }
int SystemdNotifier::reloading() { return enabled_ ? sd_notify(0, "RELOADING=1") : 0; }
int SystemdNotifier::watchdog() { return enabled_ ? sd_notify(0, "WATCHDOG=1") : 0; }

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
