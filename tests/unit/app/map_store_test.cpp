// map save / map load: where map files may be, the loop's map hold, and the control socket end
// to end against an in-process daemon that builds its map from a fake stereo camera (a
// textured wall 2 m ahead): save in IDLE, refusals in TEACH and without a map, load into a
// repeat plan, and missing, corrupt and truncated files refused with the daemon's plan unchanged.
#include "app/map_store.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "app/control_server.hpp"
#include "drivers/can_protocol.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "estimation/map_file.hpp"
#include "rt/atomic_file.hpp"
#include "rt/clock.hpp"

namespace scooter::app {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

// A rectified pair of a fronto-parallel wall: random vertical stripes, the right image the left
// shifted by the disparity (30 px: 2 m at f = 500 px, B = 0.12 m). A new pair every call.
class WallCamera final : public drivers::StereoCamera {
 public:
  WallCamera(const rt::Clock& clock, int width, int height, int disparity_px) : clock_(clock) {
    left_.create(height, width, CV_8UC1);
    right_.create(height, width, CV_8UC1);
    std::mt19937 rng(7);
    std::vector<uint8_t> stripes(static_cast<size_t>(width + disparity_px));
    for (size_t x = 0; x < stripes.size();) {
      const uint8_t value = static_cast<uint8_t>(rng() % 256);
      const size_t run = 3 + rng() % 6;
      for (size_t k = 0; k < run && x < stripes.size(); ++k) stripes[x++] = value;
    }
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        left_.at<uint8_t>(y, x) = stripes[static_cast<size_t>(x)];
        right_.at<uint8_t>(y, x) = stripes[static_cast<size_t>(x + disparity_px)];
      }
    }
  }
  bool start(std::string*) override { return true; }
  void stop() override {}
  bool latest(drivers::StereoFrame& out) override {
    left_.copyTo(out.left);
    right_.copyTo(out.right);
    out.timestamp_ns = clock_.now_ns();
    out.sequence = ++sequence_;
    return true;
  }
  drivers::CameraState state() const override { return drivers::CameraState::kStreaming; }
  drivers::CameraStats stats() const override { return {}; }
  int width() const override { return left_.cols; }
  int height() const override { return left_.rows; }

 private:
  const rt::Clock& clock_;
  cv::Mat left_, right_;
  uint64_t sequence_ = 0;
};

TEST(MapPath, RelativePathsAreInTheStateDirectoryAndNothingLeavesIt) {
  const std::string dir = "/var/lib/scooterd";
  EXPECT_EQ(resolve_map_path("lab.map", dir), "/var/lib/scooterd/lab.map");
  EXPECT_EQ(resolve_map_path("maps/../lab.map", dir), "/var/lib/scooterd/lab.map");
  EXPECT_EQ(resolve_map_path("maps/lab.map", dir), "/var/lib/scooterd/maps/lab.map");
  EXPECT_EQ(resolve_map_path("/var/lib/scooterd/a/./b.map", dir), "/var/lib/scooterd/a/b.map");
  EXPECT_EQ(resolve_map_path("lab.map", "/var/lib/scooterd/"), "/var/lib/scooterd/lab.map");
  auto problem = [&](std::string_view path) {
    try {
      resolve_map_path(path, dir);
    } catch (const MapStoreError& e) {
      EXPECT_EQ(e.kind(), MapStoreError::Kind::kPath);
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(problem("../etc/passwd"),
            "map path '../etc/passwd' is outside the state directory /var/lib/scooterd "
            "(paths.state_dir): expected a file in it, e.g. lab.map or "
            "/var/lib/scooterd/lab.map");
  EXPECT_THAT(problem("/tmp/lab.map"), HasSubstr("'/tmp/lab.map' is outside the state directory"));
  EXPECT_THAT(problem("/var/lib/scooterd2/lab.map"), HasSubstr("outside the state directory"));
  EXPECT_THAT(problem("a/../../lab.map"), HasSubstr("outside the state directory"));
  EXPECT_THAT(problem("/var/lib/scooterd"), HasSubstr("outside the state directory"));
  EXPECT_THAT(problem("maps/"), HasSubstr("'maps/' names a directory: expected a file"));
  EXPECT_THAT(problem("maps/.."), HasSubstr("names a directory"));
  EXPECT_THAT(problem(""), HasSubstr("map path is empty"));
}

class MapStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/scooter-map-store-test-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    options_.state_dir = (dir_ / "state").string();
    fs::create_directories(options_.state_dir);
    options_.map.verify_baseline_m = 0.0;  // one camera pose: every point verified at once
    options_.localization = LocalizationMethod::kOff;
    configure(options_);
    camera_ = std::make_unique<WallCamera>(clock_, options_.stereo.camera.width,
                                           options_.stereo.camera.height, 30);
    DaemonBackends backends;
    backends.can = &daemon_bus_;
    backends.camera = camera_.get();
    daemon_ = std::make_unique<Daemon>(options_, backends, clock_);
    ControlServerOptions server;
    server.socket_path = (dir_ / "control.sock").string();
    server.maps = map_store_options(options_);
    server_ = std::make_unique<ControlServer>(*daemon_, server);
    server_->start();
    daemon_->request_booted();
    fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, server.socket_path.c_str(), sizeof(a.sun_path) - 1);
    ASSERT_EQ(connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0);
    ASSERT_TRUE(step_until([&] { return server_->status().mode == Mode::kIdle; }));
  }

  // A test's own options before the daemon is built.
  virtual void configure(DaemonOptions&) {}

  void TearDown() override {
    close(fd_);
    server_.reset();
    daemon_.reset();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  void step() {
    ecu_.write(encoder_(drivers::Odometry{.travel_m = travel_m_}));
    ecu_.write(encoder_(drivers::HeadState{}));
    daemon_->step();
    std::this_thread::sleep_for(1ms);
  }

  template <typename Predicate>
  bool step_until(Predicate done, std::chrono::seconds limit = 30s) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (done()) return true;
      step();
    }
    return done();
  }

  // One request line and its reply, stepping the loop while waiting.
  json request(const json& r) {
    const std::string line = r.dump() + "\n";
    EXPECT_EQ(send(fd_, line.data(), line.size(), MSG_NOSIGNAL), static_cast<ssize_t>(line.size()));
    const auto end = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < end) {
      if (const size_t nl = buffer_.find('\n'); nl != std::string::npos) {
        json reply = json::parse(buffer_.substr(0, nl));
        buffer_.erase(0, nl + 1);
        return reply;
      }
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 2) > 0) {
        char chunk[4096];
        const ssize_t n = recv(fd_, chunk, sizeof(chunk), MSG_DONTWAIT);
        if (n <= 0) break;
        buffer_.append(chunk, static_cast<size_t>(n));
      } else {
        step();
      }
    }
    ADD_FAILURE() << "no reply to " << r.dump();
    return json();
  }

  json map(std::string_view action, std::string_view path) {
    return request({{"id", ++id_}, {"cmd", "map"}, {"action", action}, {"path", path}});
  }

  // TEACH for a second of loop time in front of the wall, then back to IDLE.
  void teach() {
    ASSERT_TRUE(request({{"cmd", "teach"}, {"action", "start"}}).value("ok", false));
    for (int i = 0; i < 20; ++i) step();
    ASSERT_GT(daemon_->map().size(), 20u);
    ASSERT_TRUE(request({{"cmd", "teach"}, {"action", "stop"}}).value("ok", false));
    ASSERT_TRUE(step_until([&] { return server_->status().mode == Mode::kIdle; }));
  }

  fs::path state(const std::string& name) const { return fs::path(options_.state_dir) / name; }

  fs::path dir_;
  DaemonOptions options_;
  rt::VirtualClock clock_{1'000'000'000};
  drivers::CanLoopbackHub hub_;
  drivers::CanLoopbackEndpoint& daemon_bus_ = hub_.add_endpoint();
  drivers::CanLoopbackEndpoint& ecu_ = hub_.add_endpoint();
  drivers::CanEncoder encoder_;
  std::unique_ptr<WallCamera> camera_;
  std::unique_ptr<Daemon> daemon_;
  std::unique_ptr<ControlServer> server_;
  int fd_ = -1;
  std::string buffer_;
  uint64_t id_ = 0;
  double travel_m_ = 0.0;  // the front wheel's, sent in every ODOMETRY
};

TEST_F(MapStoreTest, SaveWritesTheTaughtMapAndIsRefusedWithoutAMapOrWhileTeaching) {
  const json none = map("save", "a.map");
  EXPECT_FALSE(none.value("ok", true));
  EXPECT_EQ(none["error_kind"], "refused");
  EXPECT_EQ(none["error"], "'map save' refused by the daemon: no map to save: teach one first");
  EXPECT_FALSE(fs::exists(state("a.map")));

  ASSERT_TRUE(request({{"cmd", "teach"}, {"action", "start"}}).value("ok", false));
  for (int i = 0; i < 20; ++i) step();
  const json teaching = map("save", "a.map");
  EXPECT_EQ(teaching["error_kind"], "refused");
  EXPECT_THAT(teaching.value("error", ""),
              HasSubstr("not while teaching: end the teach run first"));
  ASSERT_TRUE(request({{"cmd", "teach"}, {"action", "stop"}}).value("ok", false));
  ASSERT_TRUE(step_until([&] { return server_->status().mode == Mode::kIdle; }));
  const size_t points = daemon_->map().size();
  ASSERT_GT(points, 20u);

  const json saved = map("save", "a.map");
  ASSERT_TRUE(saved.value("ok", false)) << saved.dump();
  EXPECT_EQ(saved["id"], id_);
  EXPECT_EQ(saved["cmd"], "map save");
  EXPECT_EQ(saved["file"], state("a.map").string());
  EXPECT_EQ(saved["points"], points);
  EXPECT_EQ(saved["bytes"], fs::file_size(state("a.map")));
  EXPECT_FALSE(daemon_->map_held());  // released before the reply
  const estimation::MapContents contents =
      estimation::decode_map(rt::read_file(state("a.map").string()), state("a.map").string());
  EXPECT_EQ(contents.points.size(), points);
  EXPECT_EQ(contents.viewpoints.size(), daemon_->viewpoints().size());
  EXPECT_EQ(contents.path.size(), contents.viewpoints.size());
  EXPECT_EQ(server_->counters().maps_saved, 1u);

  const json outside = map("save", "../a.map");
  EXPECT_EQ(outside["error_kind"], "invalid");
  EXPECT_THAT(outside.value("error", ""), HasSubstr("is outside the state directory"));
  EXPECT_FALSE(fs::exists(dir_ / "a.map"));
  const json no_dir = map("save", "missing/a.map");
  EXPECT_EQ(no_dir["error_kind"], "failed");
  EXPECT_THAT(no_dir.value("error", ""), HasSubstr(state("missing/a.map").string()));
  EXPECT_FALSE(daemon_->map_held());
}

TEST_F(MapStoreTest, ATeachRunStartedDuringASaveWaitsForTheMapToBeReleased) {
  teach();
  server_->stop();  // this test is the one producer of commands and consumer of results now
  const size_t points = daemon_->map().size();
  daemon_->submit({.kind = DaemonCommand::Kind::kMapHold, .id = 900});
  step();
  ASSERT_TRUE(daemon_->map_held());
  daemon_->submit({.kind = DaemonCommand::Kind::kMapHold, .id = 901});  // a second is refused
  daemon_->submit({.kind = DaemonCommand::Kind::kTeachStart, .id = 902});
  for (int i = 0; i < 10; ++i) step();
  CommandResult r;
  ASSERT_TRUE(daemon_->next_result(r));
  EXPECT_EQ(r.id, 900u);
  EXPECT_TRUE(r.accepted);
  ASSERT_TRUE(daemon_->next_result(r));
  EXPECT_EQ(r.id, 901u);
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.reason, "a map save is under way");
  ASSERT_TRUE(daemon_->next_result(r));
  EXPECT_TRUE(r.accepted) << r.reason;
  EXPECT_EQ(daemon_->mode(), Mode::kTeach);
  EXPECT_EQ(daemon_->map().size(), points) << "the loop wrote its map while it was held";
  daemon_->release_map();
  step();
  EXPECT_LT(daemon_->map().size(), points + 1);  // the new run cleared it, then integrates
  for (int i = 0; i < 5; ++i) step();
  EXPECT_GT(daemon_->map().size(), 0u);
}

TEST_F(MapStoreTest, LoadBuildsARepeatPlanAndBadFilesLeaveTheDaemonsPlanUnchanged) {
  teach();
  ASSERT_TRUE(map("save", "good.map").value("ok", false));
  const json loaded = map("load", state("good.map").string());
  ASSERT_TRUE(loaded.value("ok", false)) << loaded.dump();
  EXPECT_EQ(loaded["cmd"], "map load");
  EXPECT_EQ(loaded["points"], daemon_->map().size());
  ASSERT_TRUE(step_until([&] { return server_->status().repeat_ready; }));
  const RepeatPlan* plan = daemon_->repeat_plan();
  ASSERT_NE(plan, nullptr);
  EXPECT_EQ(plan->map().size(), daemon_->map().size());

  const std::vector<uint8_t> good = rt::read_file(state("good.map").string());
  std::vector<uint8_t> corrupt = good;
  corrupt[corrupt.size() / 2] ^= 0x5a;
  rt::write_file_atomically(state("corrupt.map").string(), corrupt);
  const std::vector<uint8_t> truncated(good.begin(), good.begin() + good.size() / 3);
  rt::write_file_atomically(state("truncated.map").string(), truncated);
  const std::vector<uint8_t> text = {'h', 'e', 'l', 'l', 'o'};
  rt::write_file_atomically(state("text.map").string(), text);
  for (const std::string name : {"missing.map", "corrupt.map", "truncated.map", "text.map"}) {
    const json r = map("load", name);
    EXPECT_FALSE(r.value("ok", true)) << name;
    EXPECT_EQ(r["error_kind"], "failed") << name;
    EXPECT_THAT(r.value("error", ""), HasSubstr(state(name).string())) << r.dump();
    for (int i = 0; i < 3; ++i) step();
    EXPECT_EQ(daemon_->repeat_plan(), plan) << name;
  }
  EXPECT_THAT(map("load", "missing.map").value("error", ""), HasSubstr("No such file"));
  EXPECT_EQ(server_->counters().maps_loaded, 1u);
  EXPECT_TRUE(server_->status().repeat_ready);

  // The loaded map is one repeat can be started on.
  const json repeat = request({{"cmd", "repeat"}});
  EXPECT_TRUE(repeat.value("ok", false)) << repeat.dump();
  EXPECT_EQ(daemon_->mode(), Mode::kRepeat);
}

// Issue 10 item 7: map save waits for the visual map's training, and it does so in a thread of
// its own: the control thread answers other clients meanwhile and the loop keeps its rate.
class MapSaveWhileTraining : public MapStoreTest {
 protected:
  void configure(DaemonOptions& o) override {
    o.visual_map.teach_spacing_m = 0.02;  // one image per step below
    o.visual_map.teach_images = 150;
    o.visual_map.min_training_images = 10;
  }
};

TEST_F(MapSaveWhileTraining, AStatusRequestIsAnsweredWhileTheSaveWaitsForTheTraining) {
  ASSERT_NE(daemon_->relocalizer(), nullptr);
  ASSERT_TRUE(request({{"cmd", "teach"}, {"action", "start"}}).value("ok", false));
  for (int i = 0; i < 150; ++i) {
    travel_m_ += 0.02;  // the wall stays ahead: every step keeps an image
    step();
  }
  ASSERT_GE(daemon_->relocalizer()->teach_kept(), 100);
  // A second client, the one that asks for the status while the first one's save runs.
  const int other = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, server_->socket_path().c_str(), sizeof(a.sun_path) - 1);
  ASSERT_EQ(connect(other, reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0);
  ASSERT_TRUE(request({{"cmd", "teach"}, {"action", "stop"}}).value("ok", false));
  ASSERT_TRUE(step_until([&] { return server_->status().mode == Mode::kIdle; }));
  ASSERT_TRUE(daemon_->relocalizer_busy()) << "the training is over already";
  const std::string save =
      json{{"id", 77}, {"cmd", "map"}, {"action", "save"}, {"path", "t.map"}}.dump() + "\n";
  ASSERT_EQ(send(fd_, save.data(), save.size(), MSG_NOSIGNAL), static_cast<ssize_t>(save.size()));
  // Status requests from the other client, answered one by one while the training runs.
  int answered_while_training = 0;
  std::string saved_reply;
  const uint64_t cycles_before = daemon_->executive().last_cycle().index;
  // The reply is due once the training is over (it takes 20 s in dev and over 2 min under ASan
  // on a busy machine): wait while it runs, up to a hard cap, then 30 s more for the write.
  const auto cap = std::chrono::steady_clock::now() + 600s;
  auto end = std::chrono::steady_clock::now() + 30s;
  std::string other_in;
  while (saved_reply.empty() && std::chrono::steady_clock::now() < end) {
    if (daemon_->relocalizer_busy()) end = std::min(cap, std::chrono::steady_clock::now() + 30s);
    const std::string status = json{{"cmd", "status"}}.dump() + "\n";
    ASSERT_EQ(send(other, status.data(), status.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(status.size()));
    const auto by = std::chrono::steady_clock::now() + 5s;
    while (other_in.find('\n') == std::string::npos && std::chrono::steady_clock::now() < by) {
      pollfd p{other, POLLIN, 0};
      if (poll(&p, 1, 2) > 0) {
        char chunk[65536];
        const ssize_t n = recv(other, chunk, sizeof(chunk), MSG_DONTWAIT);
        if (n > 0) other_in.append(chunk, static_cast<size_t>(n));
      }
      step();
    }
    const size_t nl = other_in.find('\n');
    ASSERT_NE(nl, std::string::npos) << "no status within 5 s while a save runs";
    const json reply = json::parse(other_in.substr(0, nl));
    other_in.erase(0, nl + 1);
    EXPECT_TRUE(reply.value("ok", false)) << reply.dump();
    // Read the first client's side: has its save replied?
    char chunk[4096];
    const ssize_t n = recv(fd_, chunk, sizeof(chunk), MSG_DONTWAIT);
    if (n > 0) buffer_.append(chunk, static_cast<size_t>(n));
    if (const size_t line = buffer_.find('\n'); line != std::string::npos) {
      saved_reply = buffer_.substr(0, line);
      buffer_.erase(0, line + 1);
    } else if (daemon_->relocalizer_busy() && ++answered_while_training == 1) {
      // A second save meanwhile is turned away, with the reason.
      const std::string again =
          json{{"cmd", "map"}, {"action", "save"}, {"path", "u.map"}}.dump() + "\n";
      ASSERT_EQ(send(other, again.data(), again.size(), MSG_NOSIGNAL),
                static_cast<ssize_t>(again.size()));
      const auto until = std::chrono::steady_clock::now() + 5s;
      while (other_in.find('\n') == std::string::npos && std::chrono::steady_clock::now() < until) {
        pollfd p{other, POLLIN, 0};
        if (poll(&p, 1, 2) > 0) {
          char more[65536];
          const ssize_t got = recv(other, more, sizeof(more), MSG_DONTWAIT);
          if (got > 0) other_in.append(more, static_cast<size_t>(got));
        }
        step();
      }
      const size_t end_of_line = other_in.find('\n');
      ASSERT_NE(end_of_line, std::string::npos);
      const json busy = json::parse(other_in.substr(0, end_of_line));
      other_in.erase(0, end_of_line + 1);
      EXPECT_FALSE(busy.value("ok", true));
      EXPECT_THAT(busy.value("error", ""), HasSubstr("under way")) << busy.dump();
    }
  }
  EXPECT_FALSE(fs::exists(state("u.map")));
  close(other);
  ASSERT_FALSE(saved_reply.empty()) << "the save never replied";
  EXPECT_GE(answered_while_training, 1) << "no status was answered while the training ran";
  EXPECT_GT(daemon_->executive().last_cycle().index, cycles_before + 10)
      << "the loop did not run while the save waited";
  const json saved = json::parse(saved_reply);
  ASSERT_TRUE(saved.value("ok", false)) << saved.dump();
  EXPECT_EQ(saved["id"], 77);
  EXPECT_EQ(saved["file"], state("t.map").string());
  EXPECT_TRUE(fs::exists(state("t.map")));
  // It waited for the training: its note is the training's.
  EXPECT_THAT(saved.value("visual_map_note", ""), HasSubstr("teach images"));
  EXPECT_FALSE(daemon_->relocalizer_busy());
  EXPECT_EQ(server_->counters().maps_saved, 1u);
}

}  // namespace
}  // namespace scooter::app
