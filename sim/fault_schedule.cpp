// The fault schedule of a simulated run (see fault_schedule.hpp).
#include "sim/fault_schedule.hpp"

#include <charconv>
#include <cmath>
#include <stdexcept>

namespace scooter::sim {
namespace {

[[noreturn]] void bad(std::string_view spec, const std::string& what) {
  throw std::invalid_argument("fault '" + std::string(spec) + "': " + what +
                              " (expected T:TARGET:MODE[:DURATION], e.g. 12:odometry:off:0.5)");
}

double seconds(std::string_view spec, std::string_view field, const char* name) {
  double value = 0.0;
  const auto [end, error] = std::from_chars(field.data(), field.data() + field.size(), value);
  if (error != std::errc() || end != field.data() + field.size() || !std::isfinite(value) ||
      value < 0.0) {
    bad(spec, std::string(name) + " '" + std::string(field) + "' is not a time >= 0 s");
  }
  return value;
}

}  // namespace

FaultEvent parse_fault(std::string_view spec) {
  std::vector<std::string_view> fields;
  for (std::size_t start = 0;;) {
    const std::size_t colon = spec.find(':', start);
    fields.push_back(spec.substr(start, colon == std::string_view::npos ? colon : colon - start));
    if (colon == std::string_view::npos) break;
    start = colon + 1;
  }
  if (fields.size() < 3 || fields.size() > 4) bad(spec, "wrong number of fields");
  FaultEvent e;
  e.spec = std::string(spec);
  e.at_s = seconds(spec, fields[0], "time");
  if (fields.size() == 4) e.duration_s = seconds(spec, fields[3], "duration");
  const std::string_view target = fields[1], mode = fields[2];
  if (target == "odometry" || target == "head") {
    e.target =
        target == "odometry" ? FaultEvent::Target::kOdometry : FaultEvent::Target::kHeadState;
    if (mode == "off") {
      e.mode = StreamFault::kOff;
    } else if (mode == "stuck") {
      e.mode = StreamFault::kStuck;
    } else if (mode == "noisy") {
      e.mode = StreamFault::kNoisy;
    } else {
      bad(spec, "mode '" + std::string(mode) + "' of a stream is not off, stuck or noisy");
    }
  } else if (target == "ecu") {
    if (mode != "fault") bad(spec, "the ecu's mode is 'fault', not '" + std::string(mode) + "'");
    e.target = FaultEvent::Target::kEcu;
  } else if (target == "bus") {
    if (mode != "off") bad(spec, "the bus's mode is 'off', not '" + std::string(mode) + "'");
    e.target = FaultEvent::Target::kBus;
  } else {
    bad(spec, "target '" + std::string(target) + "' is not odometry, head, ecu or bus");
  }
  return e;
}

void FaultSchedule::apply(double t_s, MockEcu& ecu, drivers::CanLoopbackHub& hub) const {
  StreamFault odometry = StreamFault::kNone, head = StreamFault::kNone;
  bool ecu_fault = false, bus_off = false;
  for (const FaultEvent& e : events_) {
    const bool active = t_s >= e.at_s && (e.duration_s <= 0.0 || t_s < e.at_s + e.duration_s);
    if (!active) continue;
    switch (e.target) {
      case FaultEvent::Target::kOdometry:
        odometry = e.mode;
        break;
      case FaultEvent::Target::kHeadState:
        head = e.mode;
        break;
      case FaultEvent::Target::kEcu:
        ecu_fault = true;
        break;
      case FaultEvent::Target::kBus:
        bus_off = true;
        break;
    }
  }
  ecu.set_fault(Stream::kOdometry, odometry);
  ecu.set_fault(Stream::kHeadState, head);
  ecu.set_ecu_fault(ecu_fault);
  hub.set_connected(!bus_off);
}

}  // namespace scooter::sim
