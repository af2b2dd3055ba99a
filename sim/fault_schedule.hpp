// Faults injected into a simulated run on a schedule, as PX4's simulated sensors do: a CAN
// stream off, stuck at its last value or noisier, the ECU reporting a fault, or the bus
// disconnected, from a time on for a while. Given to scooter-sim as --fault SPEC.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "drivers/mock/can_loopback.hpp"
#include "sim/mock_ecu.hpp"

namespace scooter::sim {

struct FaultEvent {
  enum class Target : uint8_t { kOdometry, kHeadState, kEcu, kBus };
  double at_s = 0.0;        // simulated time it starts
  double duration_s = 0.0;  // 0: to the end of the run
  Target target = Target::kOdometry;
  StreamFault mode = StreamFault::kOff;  // streams: off | stuck | noisy; ecu and bus: off
  std::string spec;                      // as given, for the report
};

// "T:TARGET:MODE[:DURATION]", T and DURATION in seconds of simulated time, TARGET one of
// odometry, head, ecu, bus; MODE off, stuck or noisy for a stream, fault for the ECU, off for
// the bus. E.g. "12:odometry:off:0.5", "20:head:stuck", "30:bus:off:2", "5:ecu:fault:1".
// Throws std::invalid_argument naming the spec, the field and what was expected.
FaultEvent parse_fault(std::string_view spec);

class FaultSchedule {
 public:
  explicit FaultSchedule(std::vector<FaultEvent> events) : events_(std::move(events)) {}

  // Sets every target to what the schedule says at simulated time t_s (idempotent; call each
  // step). Allocation-free.
  void apply(double t_s, MockEcu& ecu, drivers::CanLoopbackHub& hub) const;
  const std::vector<FaultEvent>& events() const { return events_; }

 private:
  std::vector<FaultEvent> events_;
};

}  // namespace scooter::sim
