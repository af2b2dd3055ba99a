// Real-time set-up of the loop thread (see rt_setup.hpp).
#include "rt/rt_setup.hpp"

#include <alloca.h>
#include <pthread.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace scooter::rt {

namespace {

int set_fifo_priority(int priority) {
  sched_param param{};
  param.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
}

// MCL_ONFAULT (Linux 4.4): a page is locked when it is first touched, not when it is mapped,
// so the code of every linked library (OpenCV's, LAPACK's: tens of MB the daemon never runs)
// and reserves the daemon has not used yet stay out of memory. What the loop touches during
// warm-up stays locked; see rt_setup.hpp.
int lock_all_memory(bool on_fault) {
  const int flags = MCL_CURRENT | MCL_FUTURE | (on_fault ? MCL_ONFAULT : 0);
  return mlockall(flags) == 0 ? 0 : errno;
}

int pin_to_cpu(int cpu) {
  if (cpu < 0 || cpu >= CPU_SETSIZE) return EINVAL;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<size_t>(cpu), &set);
  return pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
}

// Touches `bytes` of stack below the caller so those pages are mapped (and, after
// mlockall, locked) before the loop needs them.
[[gnu::noinline]] void touch_stack(size_t bytes) {
  auto* area = static_cast<volatile char*>(alloca(bytes));
  const auto page = static_cast<size_t>(sysconf(_SC_PAGESIZE));
  for (size_t offset = 0; offset < bytes; offset += page) area[offset] = 0;
  area[bytes - 1] = 0;
}

int prefault_stack(int kilobytes) {
  if (kilobytes <= 0) return 0;
  const size_t bytes = static_cast<size_t>(kilobytes) * 1024;
  rlimit limit{};
  if (getrlimit(RLIMIT_STACK, &limit) != 0) return errno;
  // Leave room for the frames already on the stack and those the loop adds.
  constexpr size_t kMargin = size_t{256} * 1024;
  if (limit.rlim_cur != RLIM_INFINITY && bytes + kMargin > limit.rlim_cur) return E2BIG;
  touch_stack(bytes);
  return 0;
}

std::string errno_text(int error) {
  const char* name = strerrorname_np(error);
  // Start-up only, on the thread being set up.
  return std::string(std::strerror(error)) +  // NOLINT(concurrency-mt-unsafe)
         " (" + (name != nullptr ? name : "?") + ")";
}

std::string stack_limit_text() {
  rlimit limit{};
  if (getrlimit(RLIMIT_STACK, &limit) != 0 || limit.rlim_cur == RLIM_INFINITY) return "";
  return " (stack limit " + std::to_string(limit.rlim_cur / 1024) + " KiB)";
}

}  // namespace

RtSystemCalls real_rt_system_calls() {
  return {set_fifo_priority, lock_all_memory, pin_to_cpu, prefault_stack};
}

RtSetupResult apply_rt_setup(const RtOptions& options, const RtSystemCalls& calls) {
  RtSetupResult result;
  if (options.priority < 0 || options.priority > 99) {
    result.error =
        "rt.priority must be 0..99 (0: no SCHED_FIFO), got " + std::to_string(options.priority);
    return result;
  }
  if (options.cpu < -1) {
    result.error =
        "rt.cpu must be -1 (no pinning) or a CPU number, got " + std::to_string(options.cpu);
    return result;
  }
  if (options.prefault_stack_kb < 0) {
    result.error =
        "rt.prefault_stack_kb must be >= 0, got " + std::to_string(options.prefault_stack_kb);
    return result;
  }

  // Each step: done, or one warning and on, or (require) the error that ends set-up.
  auto step = [&](const std::string& what, int error) {
    if (error == 0) {
      spdlog::info("rt: {}", what);
      result.applied.push_back(what);
      return true;
    }
    const std::string reason = what + ": " + errno_text(error);
    if (options.require) {
      result.error = "rt.require is set and a real-time step failed: " + reason;
      return false;
    }
    spdlog::warn("rt: {}; continuing without it (set rt.require = true to make this fatal)",
                 reason);
    result.degraded.push_back(reason);
    return true;
  };

  if (options.lock_memory &&
      !step(options.lock_on_fault ? "mlockall(MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT)"
                                  : "mlockall(MCL_CURRENT|MCL_FUTURE)",
            calls.lock_all_memory(options.lock_on_fault))) {
    return result;
  }
  if (options.prefault_stack_kb > 0 &&
      !step("stack prefault " + std::to_string(options.prefault_stack_kb) + " KiB" +
                stack_limit_text(),
            calls.prefault_stack(options.prefault_stack_kb))) {
    return result;
  }
  if (options.cpu >= 0 &&
      !step("CPU affinity to CPU " + std::to_string(options.cpu), calls.pin_to_cpu(options.cpu))) {
    return result;
  }
  if (options.priority > 0 && !step("SCHED_FIFO priority " + std::to_string(options.priority),
                                    calls.set_fifo_priority(options.priority))) {
    return result;
  }
  return result;
}

}  // namespace scooter::rt
