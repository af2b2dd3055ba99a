// Bus-state names and the CAN backend factory: the URI scheme picks the backend.
#include "drivers/can_bus.hpp"

#include <stdexcept>

#include "drivers/mock/can_unix.hpp"
#include "drivers/replay/replay_can_bus.hpp"
#include "drivers/socketcan/socketcan_bus.hpp"

namespace scooter::drivers {

const char* to_string(BusState state) {
  switch (state) {
    case BusState::kOk:
      return "ok";
    case BusState::kErrorWarning:
      return "error-warning";
    case BusState::kErrorPassive:
      return "error-passive";
    case BusState::kBusOff:
      return "bus-off";
    case BusState::kDisconnected:
      return "disconnected";
  }
  return "invalid";
}

std::unique_ptr<CanBus> open_can_bus(std::string_view uri, const CanBusOptions& options) {
  const auto colon = uri.find(':');
  const std::string_view scheme = colon == std::string_view::npos ? uri : uri.substr(0, colon);
  const std::string argument =
      colon == std::string_view::npos ? std::string() : std::string(uri.substr(colon + 1));
  const std::string quoted = "CAN bus '" + std::string(uri) + "'";
  if (scheme == "socketcan") {
    if (argument.empty()) {
      throw std::runtime_error(quoted + ": expected an interface, e.g. socketcan:can0");
    }
    socketcan::SocketCanOptions o;
    o.interface = argument;
    o.rx_ids = options.rx_ids;
    o.max_messages_per_read = options.max_messages_per_read;
    o.reopen_min_ns = options.reconnect_min_ns;
    o.reopen_max_ns = options.reconnect_max_ns;
    return std::make_unique<socketcan::SocketCanBus>(std::move(o));
  }
  if (scheme == "unix") {
    if (argument.empty()) {
      throw std::runtime_error(quoted +
                               ": expected a socket path, e.g. unix:/run/scooter/can.sock");
    }
    mock::UnixCanOptions o;
    o.path = argument;
    o.rx_ids = options.rx_ids;
    o.max_messages_per_read = options.max_messages_per_read;
    o.reconnect_min_ns = options.reconnect_min_ns;
    o.reconnect_max_ns = options.reconnect_max_ns;
    return std::make_unique<mock::UnixCanBus>(std::move(o));
  }
  if (scheme == "replay") {
    if (argument.empty()) {
      throw std::runtime_error(quoted + ": expected a recording directory, e.g. replay:/tmp/run1");
    }
    return std::make_unique<replay::ReplayCanBus>(argument);
  }
  throw std::runtime_error(quoted + ": unknown scheme '" + std::string(scheme) +
                           "' (expected socketcan:IF, unix:PATH or replay:DIR)");
}

}  // namespace scooter::drivers
