// The control socket client and the text rendering of replies (see scooterctl_client.hpp).
#include "app/scooterctl_client.hpp"

#include <fmt/format.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>

namespace scooter::app {
namespace {

using nlohmann::json;

std::string errno_text(int error) {
  return std::system_category().message(error);
}

int64_t remaining_ms(std::chrono::steady_clock::time_point end) {
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
  return std::max<int64_t>(0, left.count());
}

// A field as text: numbers with `precision` decimals, null as `none`, absent as "?".
std::string field(const json& object, std::string_view key, int precision = 0,
                  std::string_view none = "-") {
  const auto it = object.find(key);
  if (it == object.end()) return "?";
  if (it->is_null()) return std::string(none);
  if (it->is_number_float()) return fmt::format("{:.{}f}", it->get<double>(), precision);
  if (it->is_number()) return it->dump();
  if (it->is_boolean()) return it->get<bool>() ? "yes" : "no";
  if (it->is_string()) return it->get<std::string>();
  return it->dump();
}

}  // namespace

ControlClient::ControlClient(std::string socket_path) : path_(std::move(socket_path)) {
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if (path_.empty() || path_.size() >= sizeof(address.sun_path)) {
    throw Unreachable(
        fmt::format("socket path '{}' must be 1 to {} bytes", path_, sizeof(address.sun_path) - 1));
  }
  std::memcpy(address.sun_path, path_.data(), path_.size());
  fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw Unreachable(fmt::format("socket(): {}", errno_text(errno)));
  if (connect(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    const int error = errno;
    close(fd_);
    fd_ = -1;
    throw Unreachable(
        fmt::format("cannot reach scooterd at {}: {} (is scooterd running? the "
                    "socket is control.socket in its config; --socket PATH)",
                    path_, errno_text(error)));
  }
}

ControlClient::~ControlClient() {
  if (fd_ >= 0) close(fd_);
}

void ControlClient::send_line(std::string_view text) {
  std::string line(text);
  line += '\n';
  size_t sent = 0;
  while (sent < line.size()) {
    const ssize_t n = send(fd_, line.data() + sent, line.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      throw Unreachable(
          fmt::format("scooterd at {} closed the connection: {}", path_, errno_text(errno)));
    }
    sent += static_cast<size_t>(n);
  }
}

std::optional<std::string> ControlClient::read_line(std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (const size_t newline = buffer_.find('\n'); newline != std::string::npos) {
      std::string line = buffer_.substr(0, newline);
      buffer_.erase(0, newline + 1);
      return line;
    }
    pollfd p{fd_, POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(remaining_ms(end)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) throw Unreachable(fmt::format("poll on {}: {}", path_, errno_text(errno)));
    if (ready == 0) return std::nullopt;
    char chunk[8192];
    const ssize_t n = recv(fd_, chunk, sizeof(chunk), 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      throw Unreachable(
          fmt::format("scooterd at {}: connection lost: {}", path_, errno_text(errno)));
    }
    if (n == 0) throw Unreachable(fmt::format("scooterd at {} closed the connection", path_));
    buffer_.append(chunk, static_cast<size_t>(n));
  }
}

json ControlClient::request(json request, std::chrono::milliseconds timeout) {
  const uint64_t id = next_id_++;
  request["id"] = id;
  send_line(request.dump());
  const auto end = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto line = read_line(std::chrono::milliseconds(remaining_ms(end)));
    if (!line) {
      throw Unreachable(
          fmt::format("no reply from scooterd at {} within {} ms", path_, timeout.count()));
    }
    json reply = json::parse(*line, nullptr, false);
    if (reply.is_discarded() || !reply.is_object()) {
      throw Unreachable(fmt::format("scooterd at {} sent a line that is not a JSON object: {}",
                                    path_, line->substr(0, 80)));
    }
    const auto it = reply.find("id");
    // An error about the connection itself (oversized, too many clients) carries no id.
    if (it == reply.end() || it->is_null() ||
        (it->is_number_unsigned() && it->get<uint64_t>() == id)) {
      return reply;
    }
  }
}

std::string format_status(const json& s) {
  std::string out;
  std::string mode = field(s, "mode");
  if (const auto cause = s.find("cause"); cause != s.end() && cause->is_string()) {
    mode += fmt::format(" ({}: {})", field(s, "action"), cause->get<std::string>());
  }
  out += fmt::format("mode       {}\n", mode);
  std::string health = "ok";
  if (const auto h = s.find("health"); h != s.end() && h->is_array() && !h->empty()) {
    health.clear();
    for (const auto& flag : *h) {
      if (!health.empty()) health += ", ";
      health += flag.is_string() ? flag.get<std::string>() : flag.dump();
    }
  }
  out += fmt::format("health     {}\n", health);
  out += fmt::format("cycles     {} (deadline misses {})\n", field(s, "cycles"),
                     field(s, "deadline_misses"));
  const std::string odometry = field(s, "odometry_age_ms", 0, "none received");
  out += fmt::format(
      "odometry   {}{}\n", odometry,
      s.contains("odometry_age_ms") && s["odometry_age_ms"].is_number() ? " ms old" : "");
  out += fmt::format("travel     {} m\n", field(s, "travel_m", 2));
  out += fmt::format("manual     {}\n", field(s, "manual"));
  out += fmt::format("CAN        {}\n", field(s, "can_state"));
  if (const auto g = s.find("goal"); g != s.end() && g->is_object()) {
    // The last REPEAT's end: the fault text when it missed the goal (Daemon::missed_goal()).
    if (const auto f = g->find("fault"); f != g->end() && f->is_string()) {
      out += fmt::format("repeat     {}\n", f->get<std::string>());
    } else if (g->value("arrived", false)) {
      out += "repeat     arrived at the goal\n";
    }
  }
  if (const auto r = s.find("recording"); r != s.end() && r->is_object()) {
    out += fmt::format("recording  {} ({} CAN frames, {} pairs, {} dropped)\n", field(*r, "dir"),
                       field(*r, "can_frames"), field(*r, "pairs"), field(*r, "dropped"));
  } else if (r != s.end()) {
    out += "recording  no\n";
  }
  if (const auto r = s.find("relocalization"); r != s.end() && r->is_object()) {
    std::string where;
    if (r->contains("x_m") && (*r)["x_m"].is_number()) {
      where =
          fmt::format(" at ({}, {}) m, heading {} deg, sigma {} m", field(*r, "x_m", 3),
                      field(*r, "y_m", 3), field(*r, "heading_deg", 1), field(*r, "sigma_m", 3));
    }
    out += fmt::format("relocalize {}{}{}\n", field(*r, "message"), where,
                       s.value("visual_map_loaded", false) ? "" : " (no visual map loaded)");
  }
  if (const auto x = s.find("explore");
      x != s.end() && x->is_object() && (x->value("active", false) || x->value("count", 0) > 0)) {
    if (x->value("active", false)) {
      out += fmt::format("explore    {} under way: {} of {} images, {} of {} steps\n",
                         field(*x, "policy"), field(*x, "images"), field(*x, "max_images"),
                         field(*x, "steps"), field(*x, "max_steps"));
    } else {
      out += fmt::format("explore    {} ended: {} ({}), {} images, {} steps\n", field(*x, "policy"),
                         field(*x, "stop"), field(*x, "message"), field(*x, "images"),
                         field(*x, "steps"));
    }
  }
  if (s.contains("pose_source")) {
    const auto refusal = s.find("drive_refusal");
    out += fmt::format("pose       {}{}\n", field(s, "pose_source"),
                       refusal != s.end() && refusal->is_string()
                           ? fmt::format(" (driving not armed: {})", refusal->get<std::string>())
                           : std::string(s.value("pose_trusted", false) ? " (trusted)" : ""));
  }
  out += fmt::format("status     {} ms old\n", field(s, "status_age_ms", 0, "never received"));
  return out;
}

std::string format_stats(const json& st) {
  std::string out = fmt::format("{:<10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7}\n", "stage",
                                "budget_ms", "p50_ms", "p99_ms", "max_ms", "overruns", "skips");
  if (const auto stages = st.find("stages"); stages != st.end() && stages->is_array()) {
    for (const auto& s : *stages) {
      out += fmt::format("{:<10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7}\n", field(s, "name"),
                         field(s, "budget_ms", 3), field(s, "p50_ms", 3), field(s, "p99_ms", 3),
                         field(s, "max_ms", 3), field(s, "overruns"), field(s, "skips"));
    }
  }
  out += fmt::format(
      "loop       period {} ms, {} cycles, deadline misses {} ({} in a row now), "
      "skipped periods {}, late cycles {}\n",
      field(st, "period_ms", 1), field(st, "cycles"), field(st, "deadline_misses"),
      field(st, "consecutive_deadline_misses"), field(st, "skipped_periods"),
      field(st, "late_cycles"));
  const json wake = st.value("wake_latency_ms", json::object());
  out += fmt::format("wake-up    p50 {} ms, p99 {} ms, max {} ms\n", field(wake, "p50", 3),
                     field(wake, "p99", 3), field(wake, "max", 3));
  const json can = st.value("can", json::object());
  out += fmt::format(
      "CAN        {}: rx {} tx {}, rx dropped {}, tx dropped {}, tx errors {}, bus errors {}, "
      "malformed {}, reconnects {}, write failures {}\n",
      field(can, "state"), field(can, "rx_frames"), field(can, "tx_frames"),
      field(can, "rx_dropped"), field(can, "tx_dropped"), field(can, "tx_errors"),
      field(can, "bus_errors"), field(can, "malformed"), field(can, "reconnects"),
      field(can, "write_failures"));
  for (const std::string_view frame : {"odometry", "head_state"}) {
    const json c = can.value(std::string(frame), json::object());
    out += fmt::format(
        "  {:<10} accepted {}, wrong DLC {}, bad CRC {}, repeated counter {}, lost {}\n", frame,
        field(c, "accepted"), field(c, "wrong_dlc"), field(c, "bad_crc"),
        field(c, "repeated_counter"), field(c, "lost"));
  }
  out += fmt::format("  rejected {}, unknown IDs {}\n", field(can, "rejected"),
                     field(can, "unknown_id"));
  const auto camera = st.find("camera");
  out += fmt::format("camera     {}\n", camera == st.end() || camera->is_null()
                                            ? std::string("none in this build")
                                            : camera->dump());
  const json process = st.value("process", json::object());
  out += fmt::format("memory     peak RSS {} MB, locked {} MB\n", field(process, "peak_rss_mb", 1),
                     field(process, "locked_mb", 1));
  return out;
}

}  // namespace scooter::app
