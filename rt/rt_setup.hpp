// Real-time set-up of the loop thread: SCHED_FIFO priority, mlockall, CPU affinity and
// stack prefault. A step the system does not permit logs one warning and is left out,
// unless `require` is set; then the set-up stops with an error naming the step.
#pragma once

#include <string>
#include <vector>

namespace scooter::rt {

// The app maps the config keys rt.priority, rt.mlockall, rt.mlockall_onfault, rt.cpu,
// rt.prefault_stack_kb and rt.require onto this.
//
// Memory locking. mlockall(MCL_CURRENT | MCL_FUTURE) alone makes every mapped page resident:
// all the code of every linked library and every reserve, used or not (an idle scooterd at
// 97 MB). With lock_on_fault (MCL_ONFAULT) a page is locked once it is touched: the loop's
// code, stack (prefault_stack_kb) and preallocated buffers are touched in warm-up and stay
// locked; code the loop first runs later (a mode entered for the first time) and a reserve
// first filled later take one minor fault per page then, and are locked from that moment.
struct RtOptions {
  int priority = 0;           // SCHED_FIFO priority 1..99; 0: keep the normal scheduler
  bool lock_memory = false;   // mlockall(MCL_CURRENT | MCL_FUTURE [| MCL_ONFAULT])
  bool lock_on_fault = true;  // add MCL_ONFAULT: lock pages as they are touched
  int cpu = -1;               // pin the calling thread to this CPU; -1: no pinning
  int prefault_stack_kb = 0;  // touch this much stack now so the loop takes no page faults
  bool require = false;       // a step that fails is an error, not a warning
};

struct RtSetupResult {
  std::string error;                  // empty on success
  std::vector<std::string> applied;   // steps done, e.g. "SCHED_FIFO priority 80"
  std::vector<std::string> degraded;  // steps left out, each with its reason

  bool ok() const { return error.empty(); }
};

// The system calls behind each step, each returning 0 or an errno value. A seam for
// tests; real_rt_system_calls() is what the daemon uses.
struct RtSystemCalls {
  int (*set_fifo_priority)(int priority);  // calling thread
  int (*lock_all_memory)(bool on_fault);
  int (*pin_to_cpu)(int cpu);  // calling thread
  int (*prefault_stack)(int kilobytes);
};
RtSystemCalls real_rt_system_calls();

// Applies the steps to the calling thread (mlockall: the process), in the order memory
// lock, stack prefault, affinity, priority. Values out of range (priority outside 0..99,
// cpu < -1, negative prefault) are errors whatever `require` says.
RtSetupResult apply_rt_setup(const RtOptions& options,
                             const RtSystemCalls& calls = real_rt_system_calls());

}  // namespace scooter::rt
