// The daemon's CAN I/O (see vehicle_link.hpp).
#include "app/vehicle_link.hpp"

#include <algorithm>
#include <cmath>
#include <span>
#include <variant>

namespace scooter::app {

VehicleLink::VehicleLink(drivers::CanBus& bus, const VehicleLinkOptions& options)
    : bus_(bus), options_(options), receiver_(options.ids), encoder_(options.ids) {
  options_.max_frames_per_cycle = std::clamp<size_t>(options_.max_frames_per_cycle, 1, rx_.size());
}

void VehicleLink::sense(int64_t now_ns) {
  bus_.service(now_ns);
  state_.travel_since_last_sense_m = 0.0;
  state_.odometry_frames = 0;
  state_.step_count = 0;
  const size_t n = bus_.read(std::span(rx_.data(), options_.max_frames_per_cycle));
  for (size_t i = 0; i < n; ++i) {
    const drivers::ReceivedMessage received = receiver_.receive(rx_[i]);
    // A backend without receive time stamps leaves 0: use the time we read it.
    const int64_t stamp = received.timestamp_ns != 0 ? received.timestamp_ns : now_ns;
    if (const auto* odo = std::get_if<drivers::Odometry>(&received.message)) {
      if (state_.have_odometry) {
        const double ds = drivers::travel_delta_m(state_.odometry.travel_m, odo->travel_m);
        if (std::abs(ds) > options_.max_step_m) {
          ++state_.jumps;  // an impossible jump: keep the new reference, drop the travel
        } else {
          state_.travel_since_last_sense_m += ds;
          if (state_.step_count < state_.steps.size()) {
            state_.steps[state_.step_count++] = {ds, odo->steering_rad, stamp};
          } else {
            OdometryStep& last = state_.steps.back();
            last.travel_m += ds;
            last.steering_rad = odo->steering_rad;
            last.timestamp_ns = stamp;
          }
        }
      }
      state_.odometry = *odo;
      state_.have_odometry = true;
      state_.odometry_ns = stamp;
      ++state_.odometry_frames;
    } else if (const auto* head = std::get_if<drivers::HeadState>(&received.message)) {
      state_.head = *head;
      state_.have_head = true;
      state_.head_ns = stamp;
    }
  }
}

bool VehicleLink::odometry_stale(int64_t now_ns) const {
  return !state_.have_odometry || now_ns - state_.odometry_ns > options_.odometry_stale_ns;
}

bool VehicleLink::head_stale(int64_t now_ns) const {
  return !state_.have_head || now_ns - state_.head_ns > options_.head_stale_ns;
}

bool VehicleLink::bus_fault() const {
  const drivers::BusState s = bus_.state();
  return s == drivers::BusState::kBusOff || s == drivers::BusState::kDisconnected ||
         last_write_failed_;
}

bool VehicleLink::send(const drivers::CanFrame& frame, int64_t now_ns) {
  drivers::CanFrame out = frame;
  out.timestamp_ns = now_ns;
  const bool ok = bus_.write(out);
  if (!ok) ++write_failures_;
  return ok;
}

void VehicleLink::actuate(int64_t now_ns, const drivers::DriveCommand& drive,
                          const drivers::HeadCommand& head, const drivers::Heartbeat& heartbeat) {
  bool ok = send(encoder_(drive), now_ns);
  ok = send(encoder_(head), now_ns) && ok;
  if (now_ns >= next_heartbeat_ns_) {
    ok = send(encoder_(heartbeat), now_ns) && ok;
    next_heartbeat_ns_ = now_ns + options_.heartbeat_period_ns;
  }
  last_write_failed_ = !ok;
}

}  // namespace scooter::app
