// The mock CAN bus broker (DESIGN.md section 4): an AF_UNIX SOCK_SEQPACKET listener that
// forwards each 16-byte struct can_frame from one client to every other client. Runs on
// its own thread in tests and as the program scooter-canbus.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

namespace scooter::drivers::mock {

struct CanBrokerStats {
  uint64_t clients_accepted = 0;
  uint64_t clients_refused = 0;  // over kMaxClients
  uint64_t clients_connected = 0;
  uint64_t frames_received = 0;
  uint64_t frames_forwarded = 0;  // one per frame and receiving client
  uint64_t malformed = 0;         // messages that were not exactly 16 bytes, dropped
  uint64_t dropped = 0;           // frames a slow client had no room for
};

class CanBroker {
 public:
  static constexpr size_t kMaxClients = 64;

  // Creates, binds and listens at `path`, replacing a stale socket file. Throws
  // std::runtime_error naming the path when it is too long, exists and is not a socket,
  // another broker listens there, or a call fails.
  explicit CanBroker(std::string path);
  ~CanBroker();  // stop(), close, and remove the socket file
  CanBroker(const CanBroker&) = delete;
  CanBroker& operator=(const CanBroker&) = delete;

  // Serves on a thread of its own until stop().
  void start();
  void stop();

  const std::string& path() const { return path_; }
  CanBrokerStats stats() const;

 private:
  void run();

  std::string path_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: stop() wakes the poll
  dev_t socket_dev_ = 0;
  ino_t socket_ino_ = 0;
  std::thread thread_;
  std::atomic<uint64_t> accepted_{0}, refused_{0}, connected_{0}, received_{0}, forwarded_{0},
      malformed_{0}, dropped_{0};
};

}  // namespace scooter::drivers::mock
