// Signal handlers that set the stop and reload flags (see signals.hpp).
#include "rt/signals.hpp"

#include <signal.h>

#include <cerrno>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>

namespace scooter::rt {

namespace {

static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<int>::is_always_lock_free,
              "signal handlers may only touch lock-free atomics");

SignalFlags g_flags;

extern "C" void on_signal(int signal_number) {
  if (signal_number == SIGHUP) {
    g_flags.reload.store(true, std::memory_order_release);
  } else {
    g_flags.stop.store(true, std::memory_order_release);
  }
  g_flags.last_signal.store(signal_number, std::memory_order_release);
}

void install(int signal_number, const char* name) {
  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  if (sigaction(signal_number, &action, nullptr) != 0) {
    throw std::runtime_error(std::string("cannot install the ") + name + " handler: sigaction: " +
                             std::strerror(errno));  // NOLINT(concurrency-mt-unsafe): start-up
  }
}

}  // namespace

SignalFlags& install_signal_handlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    install(SIGTERM, "SIGTERM");
    install(SIGINT, "SIGINT");
    install(SIGHUP, "SIGHUP");
  });
  return g_flags;
}

SignalFlags& signal_flags() {
  return g_flags;
}

bool take_reload_request() {
  return g_flags.reload.exchange(false, std::memory_order_acq_rel);
}

}  // namespace scooter::rt
