// The control server against a real daemon core: a real UNIX socket in a temp directory, the
// Daemon on a VirtualClock stepped by the test with a fake ECU on the in-process CAN bus.
// Malformed, oversized and unknown requests get error replies and the daemon keeps answering.
#include "app/control_server.hpp"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "drivers/can_protocol.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "rt/clock.hpp"

namespace scooter::app {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

sockaddr_un address_of(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof(a.sun_path) - 1);
  return a;
}

// A raw client: the test decides exactly which bytes go over the socket.
class RawClient {
 public:
  explicit RawClient(const std::string& path) {
    fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const sockaddr_un a = address_of(path);
    connected_ = connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0;
  }
  ~RawClient() { close_now(); }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;

  bool connected() const { return connected_; }
  void close_now() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }
  void shut_write() { shutdown(fd_, SHUT_WR); }

  bool write_all(std::string_view bytes) {
    size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return false;
      sent += static_cast<size_t>(n);
    }
    return true;
  }

  // One step of reading (up to `wait`): appends what arrived; false at end of file or error.
  enum class Read { kData, kNothing, kEof, kError };
  Read read_some(std::chrono::milliseconds wait) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(wait.count())) <= 0) return Read::kNothing;
    char chunk[4096];
    const ssize_t n = recv(fd_, chunk, sizeof(chunk), MSG_DONTWAIT);
    if (n > 0) {
      buffer_.append(chunk, static_cast<size_t>(n));
      return Read::kData;
    }
    if (n == 0) return Read::kEof;
    last_errno_ = errno;
    return Read::kError;
  }

  std::optional<json> take_line() {
    const size_t newline = buffer_.find('\n');
    if (newline == std::string::npos) return std::nullopt;
    json line = json::parse(buffer_.substr(0, newline));
    buffer_.erase(0, newline + 1);
    return line;
  }

  int last_errno() const { return last_errno_; }
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
  bool connected_ = false;
  std::string buffer_;
  int last_errno_ = 0;
};

class ControlServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/scooter-control-test-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    socket_ = (dir_ / "control.sock").string();
    daemon_bus_ = &hub_.add_endpoint();
    ecu_ = &hub_.add_endpoint();
    DaemonBackends backends;
    backends.can = daemon_bus_;
    daemon_ = std::make_unique<Daemon>(DaemonOptions{}, backends, clock_);
    options_.socket_path = socket_;
  }

  void TearDown() override {
    server_.reset();
    daemon_.reset();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  void start_server() {
    server_ = std::make_unique<ControlServer>(*daemon_, options_);
    server_->start();
    daemon_->request_booted();
  }

  // One loop cycle with fresh ODOMETRY and HEAD_STATE from the "ECU" (and a moment of real
  // time for the server thread).
  void step() {
    drivers::Odometry odometry;
    odometry.travel_m = travel_m_;
    ecu_->write(encoder_(odometry));
    ecu_->write(encoder_(drivers::HeadState{}));
    daemon_->step();
    std::this_thread::sleep_for(1ms);
  }

  template <typename Predicate>
  bool step_until(Predicate done, std::chrono::seconds limit = 20s) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (done()) return true;
      step();
    }
    return done();
  }

  bool reach_idle() {
    return step_until([&] { return server_->status().mode == Mode::kIdle; });
  }

  // The next reply line on `client`, stepping the loop while waiting (unless step is false).
  std::optional<json> reply(RawClient& client, bool stepping = true,
                            std::chrono::seconds limit = 20s) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (auto line = client.take_line()) return line;
      const auto r = client.read_some(2ms);
      if (r == RawClient::Read::kEof || r == RawClient::Read::kError) return client.take_line();
      if (stepping) step();
    }
    return std::nullopt;
  }

  json request(RawClient& client, const std::string& line) {
    EXPECT_TRUE(client.write_all(line + "\n"));
    const auto r = reply(client);
    EXPECT_TRUE(r.has_value()) << "no reply to " << line;
    return r.value_or(json());
  }

  // Reads until end of file (true) or error/time out (false), stepping the loop.
  bool reaches_eof(RawClient& client, std::chrono::seconds limit = 20s) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      const auto r = client.read_some(2ms);
      if (r == RawClient::Read::kEof) return true;
      if (r == RawClient::Read::kError) return false;
      step();
    }
    return false;
  }

  fs::path dir_;
  std::string socket_;
  drivers::CanLoopbackHub hub_;
  drivers::CanLoopbackEndpoint* daemon_bus_ = nullptr;
  drivers::CanLoopbackEndpoint* ecu_ = nullptr;
  drivers::CanEncoder encoder_;
  double travel_m_ = 0.0;
  rt::VirtualClock clock_{1'000'000'000};
  std::unique_ptr<Daemon> daemon_;
  ControlServerOptions options_;
  std::unique_ptr<ControlServer> server_;
};

TEST_F(ControlServerTest, CreatesTheSocketWithMode0660AndRemovesItAtExit) {
  start_server();
  struct stat st {};
  ASSERT_EQ(stat(socket_.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0660u);
  server_.reset();
  EXPECT_FALSE(fs::exists(socket_));
}

TEST_F(ControlServerTest, StatusComesFromTheLoop) {
  start_server();
  ASSERT_TRUE(reach_idle());
  RawClient client(socket_);
  ASSERT_TRUE(client.connected());
  const json r = request(client, R"({"id":4,"cmd":"status"})");
  EXPECT_EQ(r["id"], 4);
  EXPECT_EQ(r["ok"], true);
  EXPECT_EQ(r["status"]["mode"], "IDLE");
  EXPECT_GT(r["status"]["cycles"].get<uint64_t>(), 0u);
  EXPECT_TRUE(r["status"]["health"].empty()) << r.dump();
}

TEST_F(ControlServerTest, CommandsAreCarriedOutByTheLoopAndRefusalsGiveItsReason) {
  start_server();
  ASSERT_TRUE(reach_idle());
  RawClient client(socket_);
  const json start = request(client, R"({"id":1,"cmd":"teach","action":"start"})");
  EXPECT_EQ(start["ok"], true) << start.dump();
  EXPECT_EQ(start["cmd"], "teach start");
  EXPECT_TRUE(step_until([&] { return server_->status().mode == Mode::kTeach; }));

  const json again = request(client, R"({"id":2,"cmd":"teach","action":"start"})");
  EXPECT_EQ(again["id"], 2);
  EXPECT_EQ(again["ok"], false);
  EXPECT_EQ(again["error_kind"], "refused");
  EXPECT_EQ(again["error"], "'teach start' refused by the daemon: already teaching");

  EXPECT_EQ(request(client, R"({"id":3,"cmd":"stop"})")["ok"], true);
  EXPECT_TRUE(step_until([&] { return server_->status().mode == Mode::kIdle; }));
  const json repeat = request(client, R"({"id":4,"cmd":"repeat"})");
  EXPECT_EQ(repeat["ok"], false);
  EXPECT_THAT(repeat["error"].get<std::string>(), HasSubstr("no valid map loaded"));
  EXPECT_EQ(server_->status().mode, Mode::kIdle);  // no state change
}

TEST_F(ControlServerTest, MalformedJsonIsAnsweredAndTheConnectionKept) {
  start_server();
  RawClient client(socket_);
  const json bad = request(client, R"({"cmd": "status")");
  EXPECT_EQ(bad["ok"], false);
  EXPECT_EQ(bad["error_kind"], "invalid");
  EXPECT_THAT(bad["error"].get<std::string>(), HasSubstr("malformed JSON"));
  const json good = request(client, R"({"id":2,"cmd":"status"})");
  EXPECT_EQ(good["ok"], true);
  EXPECT_EQ(good["id"], 2);
}

TEST_F(ControlServerTest, UnknownCommandIsAnsweredWithASuggestion) {
  start_server();
  RawClient client(socket_);
  const json r = request(client, R"({"id":5,"cmd":"stauts"})");
  EXPECT_EQ(r["id"], 5);
  EXPECT_EQ(r["ok"], false);
  EXPECT_THAT(r["error"].get<std::string>(), HasSubstr("did you mean 'status'?"));
  EXPECT_EQ(request(client, R"({"cmd":"map","action":"save","path":"/tmp/m"})")["error"],
            "'map save' not available: this server has no state directory for maps");
}

TEST_F(ControlServerTest, ADeeplyNestedRequestIsAnsweredAndTheServerLives) {
  start_server();
  RawClient client(socket_);
  const std::string deep = std::string(30000, '[') + std::string(30000, ']');
  const json r = request(client, deep);
  EXPECT_EQ(r["error_kind"], "invalid");
  EXPECT_EQ(request(client, R"({"id":2,"cmd":"status"})")["ok"], true);
}

TEST_F(ControlServerTest, OversizedLineIsAnsweredThenTheConnectionClosedCleanly) {
  start_server();
  ASSERT_TRUE(reach_idle());
  RawClient client(socket_);
  const std::string huge(kMaxRequestBytes + 4096, 'x');  // no newline at all
  std::thread writer([&] { client.write_all(huge); });
  const auto r = reply(client);
  writer.join();
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ((*r)["ok"], false);
  EXPECT_EQ((*r)["error_kind"], "too_long");
  EXPECT_THAT((*r)["error"].get<std::string>(), HasSubstr("longer than 65536 bytes"));
  EXPECT_THAT((*r)["error"].get<std::string>(), HasSubstr("closing the connection"));
  // A clean close: end of file, not a reset.
  EXPECT_TRUE(reaches_eof(client)) << "errno " << client.last_errno();
  EXPECT_EQ(server_->counters().oversized, 1u);

  RawClient next(socket_);
  EXPECT_EQ(request(next, R"({"cmd":"status"})")["status"]["mode"], "IDLE");
}

TEST_F(ControlServerTest, AnOversizedCompleteLineIsRefusedToo) {
  start_server();
  RawClient client(socket_);
  std::string line = R"({"cmd":"status","pad":")" + std::string(kMaxRequestBytes, 'p') + "\"}\n";
  std::thread writer([&] { client.write_all(line); });
  const auto r = reply(client);
  writer.join();
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ((*r)["error_kind"], "too_long");
  EXPECT_TRUE(reaches_eof(client));
}

TEST_F(ControlServerTest, SeveralClientsAtOnceEachGetTheirOwnAnswers) {
  start_server();
  ASSERT_TRUE(reach_idle());
  constexpr int kClients = 4;
  constexpr int kRequests = 15;
  std::atomic<int> good{0};
  std::atomic<int> finished{0};
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c) {
    threads.emplace_back([&, c] {
      RawClient client(socket_);
      for (int i = 0; i < kRequests && client.connected(); ++i) {
        const int id = c * 1000 + i;
        const char* cmd = i % 3 == 0 ? "stop" : (i % 3 == 1 ? "status" : "stats");
        if (!client.write_all(fmt::format(R"({{"id":{},"cmd":"{}"}})", id, cmd) + "\n")) break;
        std::optional<json> line;
        const auto end = std::chrono::steady_clock::now() + 20s;
        while (!line && std::chrono::steady_clock::now() < end) {
          line = client.take_line();
          if (!line && client.read_some(5ms) == RawClient::Read::kEof) break;
        }
        if (line && (*line)["id"] == id && (*line)["ok"] == true) ++good;
      }
      ++finished;
    });
  }
  const bool all_done = step_until([&] { return finished.load() == kClients; }, 60s);
  for (auto& t : threads) t.join();
  EXPECT_TRUE(all_done);
  EXPECT_EQ(good.load(), kClients * kRequests);
  EXPECT_GE(server_->counters().clients_accepted, static_cast<uint64_t>(kClients));
}

TEST_F(ControlServerTest, AClientLeavingMidRequestDoesNotDisturbTheOthers) {
  start_server();
  ASSERT_TRUE(reach_idle());
  {
    RawClient leaver(socket_);
    ASSERT_TRUE(leaver.write_all(R"({"id":1,"cmd":"teach","action":"start"})"
                                 "\n"));
    // Give the server a moment to take it to the loop, then hang up before the answer.
    std::this_thread::sleep_for(20ms);
  }
  // The command was valid, so the loop still carries it out.
  EXPECT_TRUE(step_until([&] { return server_->status().mode == Mode::kTeach; }));
  RawClient half(socket_);
  ASSERT_TRUE(half.write_all(R"({"cmd":"stat)"));  // half a request, then gone
  half.close_now();
  RawClient other(socket_);
  const json r = request(other, R"({"id":9,"cmd":"stop"})");
  EXPECT_EQ(r["ok"], true);
  EXPECT_EQ(r["id"], 9);
  EXPECT_TRUE(step_until([&] { return server_->status().mode == Mode::kIdle; }));
}

TEST_F(ControlServerTest, AHalfClosedClientStillGetsItsAnswer) {
  start_server();
  RawClient client(socket_);
  ASSERT_TRUE(client.write_all(R"({"id":3,"cmd":"status"})"));  // no newline: end of file ends it
  client.shut_write();
  const auto r = reply(client);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ((*r)["id"], 3);
  EXPECT_EQ((*r)["ok"], true);
  EXPECT_TRUE(reaches_eof(client));
}

TEST_F(ControlServerTest, NoAnswerFromTheLoopIsDaemonBusyAndTheServerRecovers) {
  options_.command_timeout_ns = 200'000'000;
  start_server();
  ASSERT_TRUE(reach_idle());
  RawClient client(socket_);
  ASSERT_TRUE(client.write_all(R"({"id":1,"cmd":"stop"})"
                               "\n"));
  const auto r = reply(client, /*stepping=*/false);  // the loop is stalled
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ((*r)["id"], 1);
  EXPECT_EQ((*r)["error_kind"], "busy");
  EXPECT_THAT((*r)["error"].get<std::string>(), HasSubstr("daemon busy: no answer from the loop"));
  // The loop wakes up: its late answer is dropped and the next request is answered normally.
  const json next = request(client, R"({"id":2,"cmd":"stop"})");
  EXPECT_EQ(next["id"], 2);
  EXPECT_EQ(next["ok"], true);
}

TEST_F(ControlServerTest, WatchStreamsTheStatus) {
  options_.watch_interval_ns = 20'000'000;
  start_server();
  RawClient client(socket_);
  const json first = request(client, R"({"id":8,"cmd":"watch"})");
  EXPECT_EQ(first["watch"], true);
  EXPECT_TRUE(first["status"].contains("line"));
  uint64_t last_cycles = first["status"]["cycles"].get<uint64_t>();
  int rising = 0;
  for (int i = 0; i < 5; ++i) {
    const auto r = reply(client);
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ((*r)["id"], 8);
    const uint64_t cycles = (*r)["status"]["cycles"].get<uint64_t>();
    if (cycles > last_cycles) ++rising;
    last_cycles = cycles;
  }
  EXPECT_GE(rising, 1);  // the loop ran between updates
  // A request on a watching connection is still answered, between the status lines.
  ASSERT_TRUE(client.write_all(R"({"id":9,"cmd":"stop"})"
                               "\n"));
  std::optional<json> answer;
  for (int i = 0; i < 500 && !answer; ++i) {
    const auto r = reply(client);
    ASSERT_TRUE(r.has_value());
    if ((*r)["id"] == 9) answer = r;
  }
  ASSERT_TRUE(answer.has_value());
  EXPECT_EQ((*answer)["ok"], true);
}

TEST_F(ControlServerTest, StatsCarryStagesAndCanCounters) {
  start_server();
  ASSERT_TRUE(reach_idle());
  ASSERT_TRUE(step_until([&] { return server_->stats().cycles > 5; }));
  RawClient client(socket_);
  const json r = request(client, R"({"cmd":"stats"})");
  ASSERT_EQ(r["ok"], true);
  const json& st = r["stats"];
  ASSERT_EQ(st["stages"].size(), 4u);  // no camera: no stereo and map stages
  EXPECT_EQ(st["stages"][0]["name"], "sense");
  EXPECT_EQ(st["stages"][1]["name"], "predict");
  EXPECT_EQ(st["stages"][3]["name"], "actuate");
  EXPECT_GT(st["can"]["rx_frames"].get<uint64_t>(), 0u);
  EXPECT_GT(st["can"]["odometry"]["accepted"].get<uint64_t>(), 0u);
  EXPECT_GT(st["process"]["peak_rss_mb"].get<double>(), 0.0);
}

TEST_F(ControlServerTest, TooManyClientsAreTurnedAwayWithAReason) {
  options_.max_clients = 2;
  start_server();
  RawClient a(socket_);
  RawClient b(socket_);
  EXPECT_EQ(request(a, R"({"cmd":"status"})")["ok"], true);
  EXPECT_EQ(request(b, R"({"cmd":"status"})")["ok"], true);
  RawClient c(socket_);
  const auto r = reply(c);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ((*r)["error_kind"], "too_many_clients");
  EXPECT_THAT((*r)["error"].get<std::string>(), HasSubstr("at most 2"));
}

TEST_F(ControlServerTest, AStaleSocketIsReplaced) {
  {
    // A socket file nobody listens on, as a crashed daemon leaves it.
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    const sockaddr_un a = address_of(socket_);
    ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0);
    close(fd);
  }
  ASSERT_TRUE(fs::exists(socket_));
  start_server();
  RawClient client(socket_);
  EXPECT_EQ(request(client, R"({"cmd":"status"})")["ok"], true);
}

TEST_F(ControlServerTest, StartUpErrorsNameThePathAndWhatIsWrong) {
  options_.socket_path = (dir_ / "missing" / "control.sock").string();
  try {
    ControlServer server(*daemon_, options_);
    FAIL() << "a missing directory must be an error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr(options_.socket_path));
    EXPECT_THAT(e.what(), HasSubstr("does not exist"));
  }

  options_.socket_path = (dir_ / "file").string();
  std::ofstream(options_.socket_path) << "precious";
  try {
    ControlServer server(*daemon_, options_);
    FAIL() << "a regular file must not be replaced";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("is not a socket"));
  }
  EXPECT_TRUE(fs::is_regular_file(options_.socket_path));

  options_.socket_path = socket_;
  start_server();
  try {
    ControlServer second(*daemon_, options_);
    FAIL() << "a live socket must not be taken over";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("another process is listening"));
  }
  RawClient client(socket_);
  EXPECT_EQ(request(client, R"({"cmd":"status"})")["ok"], true);  // the first one still serves
}

}  // namespace
}  // namespace scooter::app
