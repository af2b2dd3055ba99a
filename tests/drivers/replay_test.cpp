// The replay:DIR backends: a recording made by the recorder played back with its time base
// at the first service(), the daemon's own frames not fed back, the newest due pair decoded
// ahead; and a missing, corrupt or truncated recording refused with a message that names the
// file (and line) and what was expected. can-utils' log2asc reads can.log.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "drivers/can_bus.hpp"
#include "drivers/recorder.hpp"
#include "drivers/replay/recording.hpp"
#include "drivers/replay/replay_can_bus.hpp"
#include "drivers/replay/replay_stereo_camera.hpp"
#include "drivers/stereo_camera_factory.hpp"
#include "record_fakes.hpp"
#include "rt/atomic_file.hpp"
#include "rt/crc32.hpp"

namespace scooter::drivers {
namespace {

using replay::RecordingError;
using replay::ReplayCanBus;
using replay::ReplayStereoCamera;
using test::FakeBus;
using test::FakeCamera;
using test::frame;
using test::fresh_dir;

constexpr int64_t kT0 = 2'000'000'000;  // the recorded loop's first cycle
constexpr int64_t kPeriod = 50'000'000;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Six cycles: ODOMETRY and HEAD_STATE in, DRIVE_COMMAND out, a pair each cycle (taken 20 ms
// after its exposure); can.log in wall-clock time (offset 1.7e18 ns).
std::string make_recording(const std::string& name, FakeCamera* cam_out = nullptr) {
  const std::string dir = fresh_dir(name);
  FakeBus bus;
  FakeCamera local(24, 16);
  FakeCamera& cam = cam_out != nullptr ? *cam_out : local;
  RecorderOptions o;
  o.directory = dir;
  o.config_toml = "[can]\nuri = \"sim\"\n";
  o.log_time_offset_ns = 1'700'000'000'000'000'000;
  Recorder recorder(o);
  CanBus& rbus = recorder.record(bus);
  StereoCamera& rcam = recorder.record(cam);
  recorder.start();
  std::array<CanFrame, 8> rx{};
  StereoFrame out;
  for (int i = 0; i < 6; ++i) {
    const int64_t now = kT0 + i * kPeriod;
    bus.arrive(frame(0x110, now - 10'000'000, static_cast<uint8_t>(i)));
    bus.arrive(frame(0x111, now - 4'000'000, static_cast<uint8_t>(0x80 + i)));
    rbus.service(now);
    rbus.read(rx);
    cam.capture(now - 20'000'000, static_cast<uint64_t>(i));
    rcam.latest(out);
    rbus.write(frame(0x210, now, 0x40));
  }
  recorder.finish();
  return dir;
}

// Replaces a file of the recording and updates its size and CRC in the manifest, so that
// what is checked next is the content.
void rewrite(const std::string& dir, const std::string& name, const std::string& text) {
  std::ofstream(dir + "/" + name, std::ios::binary | std::ios::trunc) << text;
  auto m = nlohmann::ordered_json::parse(slurp(dir + "/manifest.json"));
  char crc[16];
  std::snprintf(crc, sizeof(crc), "%08x",
                rt::crc32({reinterpret_cast<const uint8_t*>(text.data()), text.size()}));
  m["files"][name] = {{"bytes", text.size()}, {"crc32", crc}};
  std::ofstream(dir + "/manifest.json", std::ios::trunc) << m.dump(1);
}

std::string refusal(const std::string& dir) {
  try {
    ReplayCanBus bus(dir);
    ReplayStereoCamera camera(dir);
  } catch (const RecordingError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ReplayCanBus, DeliversTheReceivedFramesWhenTheirTimeHasComeOnANewTimeBase) {
  const std::string dir = make_recording("can");
  ReplayCanBus bus(dir);
  EXPECT_EQ(bus.frames(), 12u);  // the six DRIVE_COMMANDs sent are not fed back
  std::array<CanFrame, 8> out{};
  EXPECT_EQ(bus.read(out), 0u);      // no time base before the first service()
  const int64_t base = 500'000'000;  // the replaying loop's first cycle
  bus.service(base);
  ASSERT_EQ(bus.read(out), 2u);
  EXPECT_EQ(out[0].id, 0x110u);
  EXPECT_EQ(out[0].timestamp_ns, base - 10'000'000);  // recorded time, shifted
  EXPECT_EQ(out[0].data[0], 0u);
  EXPECT_EQ(out[1].id, 0x111u);
  EXPECT_EQ(out[1].timestamp_ns, base - 4'000'000);
  bus.service(base + kPeriod - 10'000'001);  // just before the next ODOMETRY
  EXPECT_EQ(bus.read(out), 0u);
  bus.service(base + kPeriod - 10'000'000);
  ASSERT_EQ(bus.read(out), 1u);
  EXPECT_EQ(out[0].data[0], 1u);
  // A read takes at most what fits; the rest comes with the next.
  bus.service(base + 10 * kPeriod);
  EXPECT_EQ(bus.read(std::span(out.data(), 3)), 3u);
  EXPECT_EQ(bus.read(out), 6u);
  EXPECT_TRUE(bus.finished());
  EXPECT_EQ(bus.end_ns(), base + 5 * kPeriod);
  EXPECT_TRUE(bus.write(frame(0x210, 0, 0)));  // accepted and counted
  EXPECT_EQ(bus.stats().tx_frames, 1u);
  EXPECT_EQ(bus.stats().rx_frames, 12u);
  // The factory opens the same backend by URI.
  EXPECT_NE(open_can_bus("replay:" + dir), nullptr);
  EXPECT_THROW(open_can_bus("replay:"), std::runtime_error);
}

TEST(ReplayStereoCamera, DeliversTheNewestDuePairDecodedAheadWithItsRecordedStamp) {
  FakeCamera cam(24, 16);
  const std::string dir = make_recording("camera", &cam);
  ReplayStereoCamera camera(dir, 2);
  EXPECT_EQ(camera.width(), 24);
  EXPECT_EQ(camera.height(), 16);
  EXPECT_EQ(camera.pairs(), 6u);
  std::string error;
  ASSERT_TRUE(camera.start(&error));
  StereoFrame out;
  out.left.create(16, 24, CV_8UC1);
  out.right.create(16, 24, CV_8UC1);
  EXPECT_FALSE(camera.latest(out));  // no time base yet
  const int64_t base = 7'000'000'000;
  auto wait_ready = [&](int64_t now) {
    for (int i = 0; i < 20000 && !camera.ready(now); ++i) {
      std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
    return camera.ready(now);
  };
  ASSERT_TRUE(wait_ready(base));
  camera.service(base);
  ASSERT_TRUE(camera.latest(out));
  EXPECT_EQ(out.sequence, 1u);
  EXPECT_EQ(out.timestamp_ns, base - 20'000'000);
  EXPECT_FALSE(camera.latest(out));  // delivered once
  // Three cycles later: the newest due pair; the two before it are passed over and counted.
  ASSERT_TRUE(wait_ready(base + 3 * kPeriod));
  camera.service(base + 3 * kPeriod);
  ASSERT_TRUE(camera.latest(out));
  EXPECT_EQ(out.sequence, 4u);
  EXPECT_EQ(camera.stats().dropped, 2u);
  ASSERT_TRUE(wait_ready(base + 5 * kPeriod));
  camera.service(base + 5 * kPeriod);
  ASSERT_TRUE(camera.latest(out));
  EXPECT_EQ(out.sequence, 6u);
  // Bit for bit the last pair the recorded loop took.
  EXPECT_EQ(cv::norm(out.left, cam.left_, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(out.right, cam.right_, cv::NORM_INF), 0.0);
  EXPECT_TRUE(camera.finished());
  EXPECT_TRUE(camera.ready(base + 100 * kPeriod));  // nothing more is due
  camera.stop();
  EXPECT_NE(open_stereo_camera("replay:" + dir, CameraOptions{}), nullptr);
}

// With one slot the reader decodes the next pair into the very slot the loop has just
// taken: it may do so only once the loop's copy is done. Every pair delivered must be the one
// recorded, whole (a pair copied while the reader overwrote it was torn: CI saw a replay
// drift by 5e-5 m under load). TSan (concurrency label) reports the overlap itself.
TEST(ReplayStereoCamera, AOneSlotRingNeverHandsOverAPairTheReaderIsOverwriting) {
  const std::string dir = fresh_dir("one-slot");
  constexpr int kPairs = 40;
  {
    FakeCamera cam(320, 240);
    RecorderOptions o;
    o.directory = dir;
    o.config_toml = "[can]\nuri = \"sim\"\n";
    o.frame_slots = kPairs;
    Recorder recorder(o);
    StereoCamera& rcam = recorder.record(cam);
    recorder.start();
    StereoFrame taken;
    for (int i = 0; i < kPairs; ++i) {
      rcam.service(kT0 + i * kPeriod);
      cam.capture(kT0 + i * kPeriod - 20'000'000, static_cast<uint64_t>(i));
      ASSERT_TRUE(rcam.latest(taken));
    }
    recorder.finish();
  }
  ReplayStereoCamera camera(dir, 1);
  std::string error;
  ASSERT_TRUE(camera.start(&error));
  FakeCamera expected(320, 240);
  StereoFrame out;
  out.left.create(240, 320, CV_8UC1);
  out.right.create(240, 320, CV_8UC1);
  const int64_t base = 3'000'000'000;
  for (int i = 0; i < kPairs; ++i) {
    const int64_t now = base + i * kPeriod;
    for (int k = 0; k < 200000 && !camera.ready(now); ++k) {
      std::this_thread::sleep_for(std::chrono::microseconds(50));
    }
    camera.service(now);
    ASSERT_TRUE(camera.latest(out)) << "pair " << i;
    // Give the reader time to start on the next pair before the frame is checked.
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    expected.capture(0, static_cast<uint64_t>(i));
    ASSERT_EQ(out.sequence, static_cast<uint64_t>(i + 1));
    ASSERT_EQ(cv::norm(out.left, expected.left_, cv::NORM_INF), 0.0) << "pair " << i;
    ASSERT_EQ(cv::norm(out.right, expected.right_, cv::NORM_INF), 0.0) << "pair " << i;
  }
  EXPECT_EQ(camera.stats().dropped, 0u);
  camera.stop();
}

TEST(ReplayRefusal, AMissingManifestOrAnUnknownVersion) {
  std::string dir = make_recording("no-manifest");
  std::filesystem::remove(dir + "/manifest.json");
  EXPECT_NE(refusal(dir).find("manifest.json is missing"), std::string::npos) << refusal(dir);
  EXPECT_NE(refusal(dir).find(dir), std::string::npos);

  dir = make_recording("version");
  auto m = nlohmann::ordered_json::parse(slurp(dir + "/manifest.json"));
  m["version"] = 2;
  std::ofstream(dir + "/manifest.json", std::ios::trunc) << m.dump();
  EXPECT_NE(refusal(dir).find("version 2 is not known"), std::string::npos) << refusal(dir);

  dir = make_recording("not-json");
  std::ofstream(dir + "/manifest.json", std::ios::trunc) << "{\"format\": ";
  EXPECT_NE(refusal(dir).find("manifest.json is not valid JSON"), std::string::npos)
      << refusal(dir);
  EXPECT_NE(refusal(fresh_dir("absent")).find("not a directory"), std::string::npos);
}

TEST(ReplayRefusal, AFileWhoseCrcOrSizeDoesNotMatch) {
  std::string dir = make_recording("crc");
  std::string log = slurp(dir + "/can.log");
  log[log.find("110#") + 4] ^= 1;  // one bit, same size
  std::ofstream(dir + "/can.log", std::ios::binary | std::ios::trunc) << log;
  EXPECT_NE(refusal(dir).find("can.log: CRC-32"), std::string::npos) << refusal(dir);
  EXPECT_NE(refusal(dir).find("(corrupt)"), std::string::npos) << refusal(dir);

  dir = make_recording("truncated");
  const std::string png = slurp(dir + "/frames/000003-left.png");
  std::ofstream(dir + "/frames/000003-left.png", std::ios::binary | std::ios::trunc)
      << png.substr(0, png.size() / 2);
  EXPECT_NE(refusal(dir).find("frames/000003-left.png has " + std::to_string(png.size() / 2) +
                              " bytes, the manifest says " + std::to_string(png.size())),
            std::string::npos)
      << refusal(dir);
}

TEST(ReplayRefusal, ABadCanLogLineWithItsNumberAndText) {
  const std::string dir = make_recording("bad-line");
  std::string log = slurp(dir + "/can.log");
  const size_t second = log.find('\n') + 1;
  const size_t third = log.find('\n', second) + 1;
  log.replace(third, log.find('\n', third) - third, "(1700000002.040000) can0 110#0G R");
  rewrite(dir, "can.log", log);
  const std::string message = refusal(dir);
  EXPECT_NE(message.find("can.log line 3: "), std::string::npos) << message;
  EXPECT_NE(message.find("not hexadecimal"), std::string::npos) << message;
  EXPECT_NE(message.find("'(1700000002.040000) can0 110#0G R'"), std::string::npos) << message;

  // A can.log cut in the middle of a line.
  rewrite(dir, "can.log", slurp(dir + "/can.log").substr(0, 60));
  EXPECT_NE(refusal(dir).find("no newline (truncated)"), std::string::npos) << refusal(dir);
}

TEST(ReplayRefusal, AMissingFrameFileOrAnInconsistentIndex) {
  std::string dir = make_recording("missing-frame");
  std::filesystem::remove(dir + "/frames/000002-right.png");
  EXPECT_NE(refusal(dir).find("frames/000002-right.png is missing"), std::string::npos)
      << refusal(dir);

  dir = make_recording("index-order");
  std::string index = slurp(dir + "/frames/index.csv");
  const size_t row3 = index.find("3,");
  index.replace(row3, 1, "1");  // the third pair's sequence goes back to 1
  rewrite(dir, "frames/index.csv", index);
  EXPECT_NE(refusal(dir).find("frames/index.csv line 4: sequence must increase"), std::string::npos)
      << refusal(dir);

  dir = make_recording("index-fields");
  index = slurp(dir + "/frames/index.csv");
  index += "7,1,2,000007-left.png\n";
  rewrite(dir, "frames/index.csv", index);
  EXPECT_NE(refusal(dir).find("frames/index.csv line 8: expected SEQUENCE,TIMESTAMP_NS"),
            std::string::npos)
      << refusal(dir);

  dir = make_recording("index-count");
  index = slurp(dir + "/frames/index.csv");
  index.erase(index.rfind("6,"));
  rewrite(dir, "frames/index.csv", index);
  EXPECT_NE(refusal(dir).find("5 pairs, the manifest says 6"), std::string::npos) << refusal(dir);
}

TEST(CanLogWithCanUtils, Log2ascReadsTheFramesAndTheirDirection) {
  if (!std::filesystem::exists("/usr/bin/log2asc")) GTEST_SKIP() << "can-utils not installed";
  const std::string dir = make_recording("log2asc");
  const std::string command = "/usr/bin/log2asc -I " + dir + "/can.log can0";
  std::FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string text;
  char buf[4096];
  while (size_t n = std::fread(buf, 1, sizeof(buf), pipe)) text.append(buf, n);
  ASSERT_EQ(::pclose(pipe), 0) << text;
  // The date of the offset's wall clock, and each frame with its direction and bytes.
  EXPECT_NE(text.find("date "), std::string::npos) << text;
  EXPECT_NE(text.find("110             Rx   d 8 00 01 02 03 04 05 06 07"), std::string::npos)
      << text;
  EXPECT_NE(text.find("210             Tx   d 8 40 41 42 43 44 45 46 47"), std::string::npos)
      << text;
  size_t frames = 0;
  for (size_t at = text.find(" d 8 "); at != std::string::npos; at = text.find(" d 8 ", at + 1))
    ++frames;
  EXPECT_EQ(frames, 18u);
}

}  // namespace
}  // namespace scooter::drivers
