// The recording switch: idle it passes the loop's calls straight through; between start() and
// stop() it records them into a complete recording that the replay loader accepts; refusals
// (already recording, not recording, a directory that cannot be used) change nothing and say
// why; the loop's side allocates nothing (DESIGN.md sections 3 and 11).
#include "app/recording.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>

#include "drivers/replay/recording.hpp"
#include "tests/drivers/record_fakes.hpp"
#include "tests/support/alloc_guard.hpp"

namespace scooter::app {
namespace {

using drivers::test::FakeBus;
using drivers::test::FakeCamera;
using drivers::test::frame;
using drivers::test::fresh_dir;
using ::testing::HasSubstr;

drivers::RecorderOptions base_options() {
  drivers::RecorderOptions o;
  o.config_toml = "[can]\nuri = \"unix:/tmp/can.sock\"\n";
  o.log_time_offset_ns = 0;
  return o;
}

// One cycle of the loop through the switch: service, read what arrived, send one frame, and
// take the newest pair (into the loop's one frame, as the daemon does).
void cycle(RecordingSwitch& sw, FakeBus& bus, FakeCamera& camera, int64_t t_ns, uint8_t n) {
  static drivers::StereoFrame pair;
  bus.arrive(frame(0x110, t_ns, n));
  camera.capture(t_ns, n);
  sw.bus().service(t_ns);
  sw.camera()->service(t_ns);
  std::array<drivers::CanFrame, 8> in{};
  EXPECT_EQ(sw.bus().read(in), 1u);
  EXPECT_EQ(in[0].data[0], n);
  EXPECT_TRUE(sw.bus().write(frame(0x100, t_ns, n)));
  EXPECT_TRUE(sw.camera()->latest(pair));
  EXPECT_EQ(pair.timestamp_ns, t_ns);
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(RecordingSwitch, RecordsExactlyWhatTheLoopDidBetweenStartAndStop) {
  FakeBus bus;
  FakeCamera camera(64, 48);
  RecordingSwitch sw(bus, &camera, base_options());
  EXPECT_FALSE(sw.recording());
  EXPECT_FALSE(sw.state().has_value());
  cycle(sw, bus, camera, 50'000'000, 1);  // before the recording: passed through, not recorded
  EXPECT_EQ(bus.written, 1u);

  const std::string dir = fresh_dir("switch-run");
  sw.start(dir);
  EXPECT_TRUE(sw.recording());
  for (uint8_t i = 2; i <= 6; ++i) cycle(sw, bus, camera, i * 50'000'000LL, i);
  ASSERT_TRUE(sw.state().has_value());
  EXPECT_EQ(sw.state()->directory, dir);
  const RecordingState done = sw.stop();
  EXPECT_FALSE(sw.recording());
  EXPECT_EQ(done.directory, dir);
  EXPECT_EQ(done.counts.can_rx, 5u);
  EXPECT_EQ(done.counts.can_tx, 5u);
  EXPECT_EQ(done.counts.frames_written, 5u);
  EXPECT_EQ(done.counts.can_dropped + done.counts.frames_dropped, 0u);

  // Complete and readable: the replay loader checks the manifest and every file's CRC.
  const drivers::replay::Recording recording(dir);
  EXPECT_EQ(recording.can_rx(), 5u);
  EXPECT_EQ(recording.can_tx(), 5u);
  EXPECT_EQ(recording.frames_written(), 5u);
  EXPECT_EQ(recording.frame_width(), 64);
  EXPECT_EQ(recording.frame_height(), 48);
  const std::vector<uint8_t> log = recording.read_checked("can.log");
  EXPECT_THAT(std::string(log.begin(), log.end()), HasSubstr("110#0203040506070809 R"));
  EXPECT_THAT(std::string(log.begin(), log.end()),
              ::testing::Not(HasSubstr("110#0102030405060708 R")));  // the cycle before

  // After the stop the loop's calls pass through again and the recording is left as it was.
  const std::string before = slurp(dir + "/can.log");
  cycle(sw, bus, camera, 400'000'000, 8);
  EXPECT_EQ(slurp(dir + "/can.log"), before);
  EXPECT_EQ(bus.written, 7u);
}

TEST(RecordingSwitch, RefusalsSayWhyAndChangeNothing) {
  FakeBus bus;
  RecordingSwitch sw(bus, nullptr, base_options());
  EXPECT_EQ(sw.camera(), nullptr);
  try {
    sw.stop();
    FAIL() << "stop while idle";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.kind(), RecordingError::Kind::kRefused);
    EXPECT_THAT(e.what(), HasSubstr("not recording: 'record start DIR' first"));
  }

  const std::string dir = fresh_dir("switch-first");
  sw.start(dir);
  const std::string other = fresh_dir("switch-second");
  try {
    sw.start(other);
    FAIL() << "a second start";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.kind(), RecordingError::Kind::kRefused);
    EXPECT_THAT(e.what(), HasSubstr("already recording to " + dir + ": 'record stop' first"));
  }
  EXPECT_FALSE(std::filesystem::exists(other));
  EXPECT_EQ(sw.state()->directory, dir);
  sw.stop();

  // A directory that holds something, and one that cannot be created: the recorder's message.
  try {
    sw.start(dir);
    FAIL() << "a used directory";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.kind(), RecordingError::Kind::kFailed);
    EXPECT_THAT(e.what(), HasSubstr("exists and is not empty: refusing to overwrite a recording"));
  }
  EXPECT_FALSE(sw.recording());
  const std::string file = fresh_dir("switch-file");
  std::ofstream(file) << "not a directory";
  try {
    sw.start(file + "/run");
    FAIL() << "a directory below a file";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.kind(), RecordingError::Kind::kFailed);
    EXPECT_THAT(e.what(), HasSubstr("cannot create it"));
  }
  EXPECT_FALSE(sw.recording());
  // Still usable after the refusals.
  const std::string third = fresh_dir("switch-third");
  sw.start(third);
  EXPECT_EQ(sw.stop().directory, third);
  EXPECT_NO_THROW(drivers::replay::Recording{third});
}

TEST(RecordingSwitch, TheLoopSideAllocatesNothingIdleOrRecording) {
  FakeBus bus;
  FakeCamera camera(32, 24);
  RecordingSwitch sw(bus, &camera, base_options());
  cycle(sw, bus, camera, 50'000'000, 1);  // warm-up: the pair's images get their buffers
  {
    test::ExpectNoAllocations guard("idle cycles");
    for (uint8_t i = 2; i < 5; ++i) cycle(sw, bus, camera, i * 50'000'000LL, i);
  }
  sw.start(fresh_dir("switch-alloc"));
  {
    test::ExpectNoAllocations guard("recording cycles");
    for (uint8_t i = 5; i < 8; ++i) cycle(sw, bus, camera, i * 50'000'000LL, i);
  }
  EXPECT_EQ(sw.stop().counts.can_rx, 3u);
}

TEST(RecordingDirectory, IsANewDirectoryInTheStateDirectory) {
  EXPECT_EQ(resolve_record_dir("run1", "/var/lib/scooterd"), "/var/lib/scooterd/run1");
  EXPECT_EQ(resolve_record_dir("runs/a/", "/var/lib/scooterd/"), "/var/lib/scooterd/runs/a");
  EXPECT_EQ(resolve_record_dir("/var/lib/scooterd/x/../run2", "/var/lib/scooterd"),
            "/var/lib/scooterd/run2");
  const auto refused = [](std::string_view dir) {
    try {
      resolve_record_dir(dir, "/var/lib/scooterd");
    } catch (const RecordingError& e) {
      EXPECT_EQ(e.kind(), RecordingError::Kind::kPath);
      return std::string(e.what());
    }
    ADD_FAILURE() << dir << " was accepted";
    return std::string();
  };
  EXPECT_THAT(refused(""), HasSubstr("recording directory is empty: expected a directory name"));
  EXPECT_THAT(refused("../etc"),
              HasSubstr("recording directory '../etc' is outside the state directory "
                        "/var/lib/scooterd (paths.state_dir): expected a new directory in it, "
                        "e.g. run1 or /var/lib/scooterd/run1"));
  EXPECT_THAT(refused("/tmp/run"), HasSubstr("is outside the state directory"));
  EXPECT_THAT(refused("."), HasSubstr("is the state directory /var/lib/scooterd itself"));
  EXPECT_THAT(refused("a/.."), HasSubstr("itself"));
}

}  // namespace
}  // namespace scooter::app
