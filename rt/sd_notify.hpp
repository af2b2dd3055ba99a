// systemd service notification (Type=notify): a thin wrapper over libsystemd's
// sd_notify for READY=1, STATUS=, STOPPING=1 and the watchdog, and a WatchdogPinger the
// loop calls each cycle, which sends WATCHDOG=1 every half interval while it is healthy.
#pragma once

#include <sys/socket.h>
#include <sys/un.h>

#include <cstdint>
#include <string_view>

namespace scooter::rt {

// Reads NOTIFY_SOCKET and the watchdog interval (sd_watchdog_enabled: WATCHDOG_USEC,
// and WATCHDOG_PID when set) at construction. Without NOTIFY_SOCKET every call is a
// no-op returning 0. Calls return > 0 sent, 0 not under systemd, < 0 -errno.
//
// Blocking: sd_notify (used for READY, STATUS, STOPPING, RELOADING: start-up and
// shutdown) opens a datagram socket, sends and closes it; the send waits when the
// receiver's queue is full (net.unix.max_dgram_qlen, 10 by default). The loop must never
// wait, so watchdog() sends WATCHDOG=1 itself, in the same notify protocol, from a socket
// opened at construction with MSG_DONTWAIT: a full queue costs that ping (-EAGAIN,
// counted by the pinger), not the cycle. It neither allocates nor blocks.
class SystemdNotifier {
 public:
  SystemdNotifier();
  ~SystemdNotifier();
  SystemdNotifier(const SystemdNotifier&) = delete;
  SystemdNotifier& operator=(const SystemdNotifier&) = delete;

  bool enabled() const { return enabled_; }
  int64_t watchdog_interval_ns() const { return watchdog_interval_ns_; }

  int ready();
  int stopping();
  int reloading();
  int watchdog();
  // STATUS=<text>; text longer than 200 bytes is cut. Does not allocate.
  int status(std::string_view text);

 private:
  bool enabled_ = false;
  int64_t watchdog_interval_ns_ = 0;
  int watchdog_fd_ = -1;
  sockaddr_un address_{};
  socklen_t address_length_ = 0;
};

// The loop's side of the watchdog. on_cycle() is called every cycle (from the actuate
// stage) with the loop's own verdict on its health; a ping goes out when half the
// interval has passed since the last one and the loop is healthy, so systemd restarts
// a daemon whose loop is stuck *or* unhealthy. Allocation- and lock-free.
class WatchdogPinger {
 public:
  // Interval from the notifier (0: watchdog off, on_cycle does nothing).
  explicit WatchdogPinger(SystemdNotifier& notifier)
      : WatchdogPinger(notifier, notifier.watchdog_interval_ns()) {}
  WatchdogPinger(SystemdNotifier& notifier, int64_t interval_ns)
      : notifier_(&notifier), interval_ns_(interval_ns) {}

  bool active() const { return interval_ns_ > 0; }
  // True when it sent a ping.
  bool on_cycle(int64_t now_ns, bool healthy);

  uint64_t pings() const { return pings_; }
  uint64_t withheld() const { return withheld_; }  // due pings held back: unhealthy
  uint64_t failures() const { return failures_; }  // sd_notify errors

 private:
  SystemdNotifier* notifier_;
  int64_t interval_ns_;
  int64_t next_ping_ns_ = INT64_MIN;
  uint64_t pings_ = 0;
  uint64_t withheld_ = 0;
  uint64_t failures_ = 0;
};

}  // namespace scooter::rt
