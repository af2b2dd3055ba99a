// The control socket's serving thread (see control_server.hpp): accepts clients, splits their
// input into lines, answers queries from the snapshots and hands commands to the loop, matching
// the loop's answers by id.
#include "app/control_server.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace scooter::app {
namespace {

using Steady = std::chrono::steady_clock;

int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Steady::now().time_since_epoch())
      .count();
}

std::string errno_text(int error) {
  return std::system_category().message(error);
}

[[noreturn]] void fail(const std::string& path, std::string_view step, int error) {
  throw std::runtime_error(fmt::format("control socket {}: {} failed: {} (control.socket)", path,
                                       step, errno_text(error)));
}

sockaddr_un socket_address(const std::string& path) {
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof(address.sun_path)) {
    throw std::runtime_error(
        fmt::format("control socket '{}': expected a path of 1 to {} bytes (control.socket)", path,
                    sizeof(address.sun_path) - 1));
  }
  std::memcpy(address.sun_path, path.data(), path.size());
  return address;
}

// True when something accepts connections on the socket at `path`.
bool someone_listens(const sockaddr_un& address) {
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  const bool live = connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) == 0;
  close(fd);
  return live;
}

int64_t peak_rss_kb() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return usage.ru_maxrss;  // kilobytes on Linux
}

// VmLck of /proc/self/status, kilobytes; -1 if it cannot be read. The size of the mappings
// under mlockall: with MCL_ONFAULT a page of them is resident only once touched (peak RSS
// is what is in memory).
int64_t locked_kb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmLck:", 0) == 0) {
      try {
        return std::stoll(line.substr(6));
      } catch (const std::exception&) {
        return -1;
      }
    }
  }
  return -1;
}

}  // namespace

ControlServerOptions control_server_options(const config::Config& config) {
  ControlServerOptions options;
  options.socket_path = config.get_string("control.socket");
  options.limits.max_speed_m_s = config.get_double("robot.max_speed_m_s");
  options.limits.max_steering_deg = config.get_double("robot.max_steer_deg");
  options.maps = map_store_options(daemon_options(config));
  options.state_dir = config.get_string("paths.state_dir");
  return options;
}

ControlServer::ControlServer(Daemon& daemon, ControlServerOptions options)
    : daemon_(daemon), options_(std::move(options)) {
  if (options_.maps) maps_ = std::make_unique<MapStore>(*options_.maps);
  const std::string& path = options_.socket_path;
  const sockaddr_un address = socket_address(path);
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty() && !std::filesystem::is_directory(parent, ec)) {
    throw std::runtime_error(
        fmt::format("control socket {}: directory {} does not exist (control.socket; under systemd "
                    "RuntimeDirectory=scooterd creates /run/scooterd)",
                    path, parent.string()));
  }
  struct stat existing {};
  if (lstat(path.c_str(), &existing) == 0) {
    if (!S_ISSOCK(existing.st_mode)) {
      throw std::runtime_error(fmt::format(
          "control socket {}: the path exists and is not a socket; refusing to replace it "
          "(control.socket)",
          path));
    }
    if (someone_listens(address)) {
      throw std::runtime_error(fmt::format(
          "control socket {}: another process is listening on it (is scooterd already running?)",
          path));
    }
    if (unlink(path.c_str()) != 0) fail(path, "removing the stale socket", errno);
    spdlog::info("control socket {}: replaced a stale socket", path);
  }

  listen_fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) fail(path, "socket()", errno);
  auto cleanup = [&](std::string_view step) {
    const int error = errno;
    close(listen_fd_);
    listen_fd_ = -1;
    fail(path, step, error);
  };
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    cleanup("bind()");
  }
  // Before listen(): nobody can connect until the mode is right.
  if (chmod(path.c_str(), 0660) != 0) {
    const int error = errno;
    unlink(path.c_str());
    errno = error;
    cleanup("chmod 0660");
  }
  struct stat created {};
  if (stat(path.c_str(), &created) == 0) {
    socket_inode_ = created.st_ino;
    socket_device_ = created.st_dev;
  }
  if (listen(listen_fd_, 16) != 0) {
    const int error = errno;
    unlink(path.c_str());
    errno = error;
    cleanup("listen()");
  }
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    const int error = errno;
    unlink(path.c_str());
    errno = error;
    cleanup("eventfd()");
  }
}

ControlServer::~ControlServer() {
  stop();
  if (wake_fd_ >= 0) close(wake_fd_);
  if (listen_fd_ >= 0) close(listen_fd_);
  // Remove the socket only if it is still the one we made (not a successor's).
  struct stat now {};
  if (socket_inode_ != 0 && lstat(options_.socket_path.c_str(), &now) == 0 &&
      now.st_ino == socket_inode_ && now.st_dev == socket_device_) {
    unlink(options_.socket_path.c_str());
  }
}

void ControlServer::start() {
  if (thread_.joinable()) return;
  stop_.store(false, std::memory_order_release);
  thread_ = std::thread([this] { run(); });
}

void ControlServer::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_release);
  const uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = write(wake_fd_, &one, sizeof(one));
  thread_.join();
}

DaemonStatus ControlServer::status() const {
  std::lock_guard lock(snapshot_mutex_);
  return status_;
}

rt::ExecutiveStats ControlServer::stats() const {
  std::lock_guard lock(snapshot_mutex_);
  return stats_;
}

ControlServerCounters ControlServer::counters() const {
  std::lock_guard lock(snapshot_mutex_);
  return counters_;
}

struct ControlServer::Client {
  int fd = -1;
  uint64_t serial = 0;
  std::string in;
  std::string out;
  bool awaiting = false;     // a command is with the loop; later lines wait their turn
  bool peer_closed = false;  // end of file read: answer what is buffered, then close
  bool closing = false;      // after an oversized line: discard input until EOF or close_by
  int64_t close_by_ns = 0;
  bool watching = false;
  ReplyId watch_id;
  int64_t next_watch_ns = 0;
  bool write_shut = false;
  bool dead = false;
};

struct ControlServer::Pending {
  uint64_t tag = 0;  // the DaemonCommand id
  uint64_t client = 0;
  ReplyId id;
  std::string name;
  int64_t deadline_ns = 0;
  std::string map_file;  // map save: the loop holds its map for us once it accepts
};

// The serving thread's state: touched by that thread only.
class ControlServer::Worker {
 public:
  explicit Worker(ControlServer& server) : s_(server), o_(server.options_) {}

  ~Worker() {
    // A save under way is finished (its request was valid); its reply has nobody to go to.
    if (save_thread_.joinable()) save_thread_.join();
    for (auto& c : clients_) close(c->fd);
  }

  void run() {
    std::vector<pollfd> fds;
    while (!s_.stop_.load(std::memory_order_acquire)) {
      fds.clear();
      fds.push_back({s_.wake_fd_, POLLIN, 0});
      fds.push_back({s_.listen_fd_, POLLIN, 0});
      // A client with nothing to wait for is left out (-1): poll would report its hang-up
      // again and again.
      for (const auto& c : clients_) {
        const short events = events_of(*c);
        fds.push_back({events != 0 ? c->fd : -1, events, 0});
      }
      // Wake often while an answer or a watch update is due; otherwise only to keep the
      // snapshots fresh for the supervisor (a request wakes poll at once).
      const bool busy = !pending_.empty() || watchers() > 0 || closing() > 0 || save_ != nullptr;
      const int64_t interval_ns = busy ? o_.poll_interval_ns : o_.idle_poll_interval_ns;
      const int timeout_ms = static_cast<int>(std::max<int64_t>(1, interval_ns / 1'000'000));
      const int n = poll(fds.data(), fds.size(), timeout_ms);
      if (n < 0 && errno != EINTR) {
        spdlog::error("control socket: poll failed: {}", errno_text(errno));
        return;
      }
      if (fds[0].revents & POLLIN) {
        uint64_t value = 0;
        [[maybe_unused]] const ssize_t r = read(s_.wake_fd_, &value, sizeof(value));
      }
      refresh();
      finish_save();
      const int64_t now = steady_ns();
      // Clients first (their fds are at index 2..), then new ones, so indices stay valid.
      for (size_t i = 0; i < clients_.size(); ++i) service(*clients_[i], fds[i + 2].revents, now);
      if (fds[1].revents & POLLIN) accept_clients();
      expire_pending(now);
      send_watches(now);
      for (auto& c : clients_) flush(*c);
      reap();
    }
  }

 private:
  size_t watchers() const {
    return static_cast<size_t>(
        std::count_if(clients_.begin(), clients_.end(), [](const auto& c) { return c->watching; }));
  }
  size_t closing() const {
    return static_cast<size_t>(
        std::count_if(clients_.begin(), clients_.end(), [](const auto& c) { return c->closing; }));
  }

  static short events_of(const Client& c) {
    short events = 0;
    if (!c.peer_closed) events |= POLLIN;
    if (!c.out.empty()) events |= POLLOUT;
    return events;
  }

  void count(uint64_t ControlServerCounters::*field) {
    std::lock_guard lock(s_.snapshot_mutex_);
    ++(s_.counters_.*field);
  }

  // The only consumer of the loop's status, statistics and results.
  void refresh() {
    DaemonStatus status;
    const bool new_status = s_.daemon_.read_status(status);
    rt::ExecutiveStats stats;
    const bool new_stats = s_.daemon_.executive().read_published_stats(stats);
    if (new_status || new_stats) {
      std::lock_guard lock(s_.snapshot_mutex_);
      if (new_status) {
        s_.status_ = status;
        status_seen_ns_ = steady_ns();
      }
      if (new_stats) s_.stats_ = stats;
    }
    CommandResult result;
    while (s_.daemon_.next_result(result)) answer(result);
  }

  void answer(const CommandResult& result) {
    const auto it = std::find_if(pending_.begin(), pending_.end(),
                                 [&](const Pending& p) { return p.tag == result.id; });
    if (it == pending_.end()) {
      // A map hold granted after its request timed out: nobody will read the map; let go.
      const auto orphan = std::find(orphan_holds_.begin(), orphan_holds_.end(), result.id);
      if (orphan != orphan_holds_.end()) {
        orphan_holds_.erase(orphan);
        if (result.accepted) s_.daemon_.release_map();
      }
      spdlog::warn("control socket: the loop answered command {} after it timed out ({})",
                   result.id, result.accepted ? "accepted" : result.reason);
      return;
    }
    const Pending pending = *it;
    pending_.erase(it);
    Client* c = find(pending.client);
    if (!pending.map_file.empty() && result.accepted) {
      // The save is carried out even when its client has left: the request was valid. The
      // client's later lines wait for its reply; other clients are served meanwhile.
      start_save(c, pending);
      return;
    }
    if (c == nullptr) return;  // it left before the answer came
    c->awaiting = false;
    if (result.accepted) {
      nlohmann::ordered_json fields;
      fields["cmd"] = pending.name;
      c->out += reply_ok(pending.id, fields);
    } else {
      error(*c, pending.id, ErrorKind::kRefused, refusal_message(pending.name, result.reason));
    }
    process_lines(*c, steady_ns());
  }

  // The loop granted the hold of `pending` (a map save): snapshot and release here (quick),
  // then the rest in the save thread: it waits for the visual map's training (issue 10 item 7),
  // encodes and writes; finish_save() replies once it is done. The server's thread never waits.
  void start_save(Client* c, const Pending& pending) {
    estimation::MapContents contents;
    try {
      contents = s_.maps_->snapshot_held(s_.daemon_, pending.map_file);
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
      if (c != nullptr) {
        error(*c, pending.id, ErrorKind::kFailed, e.what());
        c->awaiting = false;
        process_lines(*c, steady_ns());
      }
      return;
    }
    save_ = std::make_unique<SaveJob>();
    save_->pending = pending;
    save_done_.store(false, std::memory_order_release);
    save_thread_ = std::thread([this, job = save_.get(), snapshot = std::move(contents)]() mutable {
      try {
        job->result = s_.maps_->write(s_.daemon_, std::move(snapshot), job->pending.map_file);
      } catch (const std::exception& e) {
        job->error = e.what();
      }
      save_done_.store(true, std::memory_order_release);
      const uint64_t one = 1;
      [[maybe_unused]] const ssize_t n = ::write(s_.wake_fd_, &one, sizeof(one));
    });
  }

  // The save thread is done: its reply goes to its client (if it is still there).
  void finish_save() {
    if (!save_ || !save_done_.load(std::memory_order_acquire)) return;
    save_thread_.join();
    const std::unique_ptr<SaveJob> job = std::move(save_);
    const Pending& pending = job->pending;
    Client* c = find(pending.client);
    if (job->result) {
      const MapSaveResult& r = *job->result;
      count(&ControlServerCounters::maps_saved);
      spdlog::info("map save: {} ({} points, {} viewpoints, {} bytes)", r.file, r.points,
                   r.viewpoints, r.bytes);
      if (c != nullptr) {
        nlohmann::ordered_json fields;
        fields["cmd"] = pending.name;
        fields["file"] = r.file;
        fields["points"] = r.points;
        fields["viewpoints"] = r.viewpoints;
        fields["bytes"] = r.bytes;
        fields["visual_map"] = r.visual_map;
        fields["visual_landmarks"] = r.visual_landmarks;
        fields["visual_map_note"] = r.visual_map_note;
        c->out += reply_ok(pending.id, fields);
      }
    } else {
      spdlog::error("{}", job->error);
      if (c != nullptr) error(*c, pending.id, ErrorKind::kFailed, job->error);
    }
    if (c != nullptr) {
      c->awaiting = false;
      process_lines(*c, steady_ns());
    }
  }

  // map save|load PATH: load is done here at once; save first asks the loop to hold its map.
  void map_request(Client& c, const ParsedRequest& request, int64_t now) {
    if (!s_.maps_) {
      error(c, request.id, ErrorKind::kUnavailable,
            fmt::format("'{}' not available: this server has no state directory for maps",
                        request.name));
      return;
    }
    std::string file;
    try {
      file = resolve_map_path(request.map_path, s_.maps_->options().state_dir);
    } catch (const MapStoreError& e) {
      error(c, request.id, ErrorKind::kInvalid, e.what());
      return;
    }
    if (request.map_action == MapAction::kSave) {
      if (save_) {
        error(c, request.id, ErrorKind::kBusy,
              fmt::format("'map save' busy: the save of {} is under way (it may wait for the "
                          "visual map's training); try again when it has replied",
                          save_->pending.map_file));
        return;
      }
      DaemonCommand command;
      command.kind = DaemonCommand::Kind::kMapHold;
      submit(c, request, command, now, file);
      return;
    }
    try {
      const MapLoadResult r = s_.maps_->load(s_.daemon_, file);
      count(&ControlServerCounters::maps_loaded);
      spdlog::info("map load: {} ({} points, {} viewpoints): offered to the loop for repeat",
                   r.file, r.points, r.viewpoints);
      nlohmann::ordered_json fields;
      fields["cmd"] = request.name;
      fields["file"] = r.file;
      fields["points"] = r.points;
      fields["viewpoints"] = r.viewpoints;
      fields["path_poses"] = r.path_poses;
      fields["visual_map"] = r.visual_map;
      fields["visual_landmarks"] = r.visual_landmarks;
      c.out += reply_ok(request.id, fields);
    } catch (const MapStoreError& e) {
      spdlog::warn("{}", e.what());
      error(c, request.id,
            e.kind() == MapStoreError::Kind::kBusy ? ErrorKind::kBusy : ErrorKind::kFailed,
            e.what());
    }
  }

  // record start DIR|stop: the switch does it at once; the loop only sees its pointers change.
  void record_request(Client& c, const ParsedRequest& request) {
    RecordingSwitch* recording = o_.recording;
    if (recording == nullptr || o_.state_dir.empty()) {
      error(c, request.id, ErrorKind::kUnavailable,
            fmt::format("'{}' not available: this server has no recorder", request.name));
      return;
    }
    nlohmann::ordered_json fields;
    fields["cmd"] = request.name;
    try {
      if (request.record_action == RecordAction::kStart) {
        const std::string dir = resolve_record_dir(request.record_dir, o_.state_dir);
        recording->start(dir);
        count(&ControlServerCounters::recordings_started);
        spdlog::info("record start: recording to {}", dir);
        fields["dir"] = dir;
      } else {
        const RecordingState r = recording->stop();
        count(&ControlServerCounters::recordings_stopped);
        const drivers::RecordingCounts& n = r.counts;
        spdlog::info(
            "record stop: recorded {}: {} CAN frames received, {} sent, {} pairs; dropped {} "
            "frames, {} pairs",
            r.directory, n.can_rx, n.can_tx, n.frames_written, n.can_dropped, n.frames_dropped);
        fields["dir"] = r.directory;
        fields["can_rx"] = n.can_rx;
        fields["can_tx"] = n.can_tx;
        fields["pairs"] = n.frames_written;
        fields["can_dropped"] = n.can_dropped;
        fields["pairs_dropped"] = n.frames_dropped;
      }
    } catch (const RecordingError& e) {
      spdlog::warn("{}: {}", request.name, e.what());
      const ErrorKind kind = e.kind() == RecordingError::Kind::kPath      ? ErrorKind::kInvalid
                             : e.kind() == RecordingError::Kind::kRefused ? ErrorKind::kRefused
                                                                          : ErrorKind::kFailed;
      error(c, request.id, kind, fmt::format("'{}': {}", request.name, e.what()));
      return;
    }
    c.out += reply_ok(request.id, fields);
  }

  void expire_pending(int64_t now) {
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (now < it->deadline_ns) {
        ++it;
        continue;
      }
      if (!it->map_file.empty()) orphan_holds_.push_back(it->tag);
      count(&ControlServerCounters::busy);
      if (Client* c = find(it->client)) {
        c->awaiting = false;
        error(*c, it->id, ErrorKind::kBusy,
              fmt::format("daemon busy: no answer from the loop within {} ms ('{}' may still be "
                          "carried out)",
                          o_.command_timeout_ns / 1'000'000, it->name));
        process_lines(*c, now);
      }
      it = pending_.erase(it);
    }
  }

  void accept_clients() {
    for (;;) {
      const int fd = accept4(s_.listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        if (errno != EAGAIN && errno != EINTR && errno != ECONNABORTED) {
          spdlog::warn("control socket: accept failed: {}", errno_text(errno));
        }
        return;
      }
      if (clients_.size() >= o_.max_clients) {
        count(&ControlServerCounters::clients_refused);
        const std::string text =
            reply_error(std::nullopt, ErrorKind::kTooManyClients,
                        fmt::format("too many clients: at most {} at a time", o_.max_clients));
        [[maybe_unused]] const ssize_t w = send(fd, text.data(), text.size(), MSG_NOSIGNAL);
        shutdown(fd, SHUT_WR);
        close(fd);
        continue;
      }
      auto c = std::make_unique<Client>();
      c->fd = fd;
      c->serial = ++next_serial_;
      clients_.push_back(std::move(c));
      count(&ControlServerCounters::clients_accepted);
      spdlog::debug("control socket: client {} connected", next_serial_);
    }
  }

  void service(Client& c, short revents, int64_t now) {
    if (c.dead) return;
    if (revents & POLLNVAL) {
      c.dead = true;
      return;
    }
    if ((revents & (POLLIN | POLLHUP | POLLERR)) && !c.peer_closed) read_input(c, now);
    if (c.closing) {
      c.in.clear();
      if (c.peer_closed || now >= c.close_by_ns) c.dead = c.out.empty() || now >= c.close_by_ns;
      return;
    }
    process_lines(c, now);
  }

  void read_input(Client& c, int64_t now) {
    char buffer[16384];
    for (;;) {
      const ssize_t n = recv(c.fd, buffer, sizeof(buffer), MSG_DONTWAIT);
      if (n > 0) {
        if (c.closing) continue;  // discarded
        c.in.append(buffer, static_cast<size_t>(n));
        // Lines wait while a command is with the loop; a client that piles up more than a few
        // lines' worth meanwhile is flooding.
        if (c.in.size() > 4 * (o_.max_line_bytes + 1)) {
          count(&ControlServerCounters::clients_dropped);
          error(c, std::nullopt, ErrorKind::kTooLong,
                fmt::format("more than {} bytes of requests waiting: closing the connection",
                            4 * (o_.max_line_bytes + 1)));
          begin_close(c, now);
        }
        continue;
      }
      if (n == 0) {
        c.peer_closed = true;
        return;
      }
      if (errno == EINTR) continue;
      if (errno != EAGAIN) c.dead = true;  // EWOULDBLOCK is EAGAIN on Linux
      return;
    }
  }

  void process_lines(Client& c, int64_t now) {
    while (!c.awaiting && !c.closing && !c.dead) {
      const size_t newline = c.in.find('\n');
      if (newline == std::string::npos) {
        if (c.in.size() > o_.max_line_bytes) {
          oversized(c, c.in.size(), now, true);
          return;
        }
        // At end of file a last line without its newline is still a request.
        if (c.peer_closed && !c.in.empty()) {
          std::string line = std::move(c.in);
          c.in.clear();
          handle_line(c, line, now);
          continue;
        }
        return;
      }
      if (newline > o_.max_line_bytes) {
        oversized(c, newline, now, false);
        return;
      }
      std::string line = c.in.substr(0, newline);
      c.in.erase(0, newline + 1);
      handle_line(c, line, now);
    }
  }

  void oversized(Client& c, size_t bytes, int64_t now, bool partial) {
    count(&ControlServerCounters::oversized);
    error(c, std::nullopt, ErrorKind::kTooLong,
          fmt::format("request line {}{} bytes is longer than {} bytes: closing the connection",
                      partial ? "of at least " : "of ", bytes, o_.max_line_bytes));
    spdlog::warn("control socket: client {} sent a line of {}{} bytes; closing", c.serial,
                 partial ? "at least " : "", bytes);
    begin_close(c, now);
  }

  void begin_close(Client& c, int64_t now) {
    c.closing = true;
    c.watching = false;
    c.in.clear();
    c.close_by_ns = now + o_.close_drain_ns;
  }

  void handle_line(Client& c, std::string& line, int64_t now) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t\r") == std::string::npos) return;  // blank line
    count(&ControlServerCounters::requests);
    const ParsedRequest request = parse_request(line, o_.limits);
    switch (request.kind) {
      case ParsedRequest::Kind::kError:
        error(c, request.id, request.error_kind, request.error);
        return;
      case ParsedRequest::Kind::kQuery:
        query(c, request, now);
        return;
      case ParsedRequest::Kind::kCommand:
        submit(c, request, request.command, now, {});
        return;
      case ParsedRequest::Kind::kMap:
        map_request(c, request, now);
        return;
      case ParsedRequest::Kind::kRecord:
        record_request(c, request);
        return;
    }
  }

  void query(Client& c, const ParsedRequest& request, int64_t now) {
    nlohmann::ordered_json fields;
    switch (request.query) {
      case Query::kStatus:
        fields["status"] = status_json(now);
        break;
      case Query::kStats: {
        rt::ExecutiveStats stats;
        DaemonStatus status;
        {
          std::lock_guard lock(s_.snapshot_mutex_);
          stats = s_.stats_;
          status = s_.status_;
        }
        fields["stats"] = stats_to_json(stats, status, peak_rss_kb(), locked_kb());
        break;
      }
      case Query::kWatch:
        c.watching = true;
        c.watch_id = request.id;
        c.next_watch_ns = now + o_.watch_interval_ns;
        fields["watch"] = true;
        fields["interval_ms"] = o_.watch_interval_ns / 1'000'000;
        fields["status"] = status_json(now);
        break;
    }
    c.out += reply_ok(request.id, fields);
  }

  nlohmann::ordered_json status_json(int64_t now) {
    DaemonStatus status;
    {
      std::lock_guard lock(s_.snapshot_mutex_);
      status = s_.status_;
    }
    std::optional<RecordingStatus> recording;
    if (o_.recording != nullptr) {
      if (const std::optional<RecordingState> r = o_.recording->state()) {
        const drivers::RecordingCounts& n = r->counts;
        recording = RecordingStatus{r->directory, n.can_rx + n.can_tx, n.frames_written,
                                    n.can_dropped + n.frames_dropped};
      }
    }
    return status_to_json(status, status_seen_ns_ > 0 ? now - status_seen_ns_ : -1, recording);
  }

  void submit(Client& c, const ParsedRequest& request, DaemonCommand command, int64_t now,
              std::string map_file) {
    command.id = ++next_tag_;
    if (!s_.daemon_.submit(command)) {
      count(&ControlServerCounters::busy);
      error(c, request.id, ErrorKind::kBusy,
            fmt::format("daemon busy: the command queue is full; '{}' was not taken, try again",
                        request.name));
      return;
    }
    count(&ControlServerCounters::commands);
    pending_.push_back({command.id, c.serial, request.id, request.name, now + o_.command_timeout_ns,
                        std::move(map_file)});
    c.awaiting = true;
  }

  void send_watches(int64_t now) {
    for (auto& c : clients_) {
      if (!c->watching || c->dead || c->closing || now < c->next_watch_ns) continue;
      nlohmann::ordered_json fields;
      fields["status"] = status_json(now);
      c->out += reply_ok(c->watch_id, fields);
      c->next_watch_ns = std::max(c->next_watch_ns + o_.watch_interval_ns, now);
    }
  }

  void error(Client& c, ReplyId id, ErrorKind kind, std::string_view message) {
    count(&ControlServerCounters::errors);
    c.out += reply_error(id, kind, message);
  }

  void flush(Client& c) {
    while (!c.dead && !c.out.empty()) {
      const ssize_t n = send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        c.out.erase(0, static_cast<size_t>(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EAGAIN) break;
      c.dead = true;  // EPIPE, ECONNRESET: the client is gone
    }
    if (c.out.size() > o_.max_output_bytes) {
      count(&ControlServerCounters::clients_dropped);
      spdlog::warn(
          "control socket: client {} does not read its replies ({} bytes waiting); "
          "disconnecting it",
          c.serial, c.out.size());
      c.dead = true;
    }
    // After the error reply of an oversized line: end of file for the client, then discard
    // what it still sends until it closes (or close_drain_ns passes).
    if (c.closing && c.out.empty() && !c.write_shut) {
      shutdown(c.fd, SHUT_WR);
      c.write_shut = true;
    }
    // Half-closed by the client and everything answered: done.
    if (c.peer_closed && !c.awaiting && !c.watching && c.out.empty() && c.in.empty()) {
      c.dead = true;
    }
  }

  void reap() {
    for (auto it = clients_.begin(); it != clients_.end();) {
      if ((*it)->dead) {
        spdlog::debug("control socket: client {} disconnected", (*it)->serial);
        close((*it)->fd);
        it = clients_.erase(it);
      } else {
        ++it;
      }
    }
  }

  Client* find(uint64_t serial) {
    for (auto& c : clients_) {
      if (c->serial == serial) return c->dead ? nullptr : c.get();
    }
    return nullptr;
  }

  ControlServer& s_;
  const ControlServerOptions& o_;
  std::vector<std::unique_ptr<Client>> clients_;
  std::deque<Pending> pending_;
  std::vector<uint64_t> orphan_holds_;  // map holds whose request timed out
  // The map save under way (start_save, finish_save): the job is the save thread's until it
  // sets save_done_.
  struct SaveJob {
    Pending pending;
    std::optional<MapSaveResult> result;
    std::string error;
  };
  std::unique_ptr<SaveJob> save_;
  std::thread save_thread_;
  std::atomic<bool> save_done_{false};
  uint64_t next_serial_ = 0;
  uint64_t next_tag_ = 0;
  int64_t status_seen_ns_ = 0;
};

void ControlServer::run() {
  try {
    Worker worker(*this);
    worker.run();
  } catch (const std::exception& e) {
    // Out of memory or similar: the operator interface is lost, the loop carries on.
    spdlog::error("control socket: the server stopped: {}", e.what());
  }
}

}  // namespace scooter::app
