// Process signals as flags the loop polls: SIGTERM and SIGINT request a stop, SIGHUP a
// configuration reload. The handlers only store to lock-free atomics (async-signal-safe);
// the executive checks the stop flag after every sleep, so it ends within one period.
#pragma once

#include <atomic>

namespace scooter::rt {

struct SignalFlags {
  std::atomic<bool> stop{false};
  std::atomic<bool> reload{false};
  std::atomic<int> last_signal{0};  // the signal number that arrived last
};

// Installs the handlers (sigaction, SA_RESTART) once; later calls only return the flags.
// Throws std::runtime_error naming the signal and the errno text if sigaction fails.
SignalFlags& install_signal_handlers();

// The process-wide flags (whether or not the handlers are installed).
SignalFlags& signal_flags();

// True once per SIGHUP (or burst of them): clears the reload flag.
bool take_reload_request();

}  // namespace scooter::rt
