// The recorder: candump -L lines as can-utils writes them, what a recording directory holds,
// a full queue that drops and counts instead of blocking, and a loop side that never
// allocates (DESIGN.md sections 3 and 11).
#include "drivers/recorder.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "drivers/candump_log.hpp"
#include "record_fakes.hpp"
#include "rt/atomic_file.hpp"
#include "rt/crc32.hpp"
#include "tests/support/alloc_guard.hpp"

namespace scooter::drivers {
namespace {

using test::FakeBus;
using test::FakeCamera;
using test::frame;
using test::fresh_dir;

std::string line_of(const CanFrame& f, CanDirection d, const char* iface = "can0") {
  char buf[kCandumpLineMax];
  const size_t n = format_candump_line(f, d, iface, buf);
  return std::string(buf, n);
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

RecorderOptions options_for(const std::string& dir) {
  RecorderOptions o;
  o.directory = dir;
  o.config_toml = "[can]\nuri = \"sim\"\n";
  o.log_time_offset_ns = 0;
  return o;
}

TEST(CandumpLog, WritesTheLineCandumpWritesWithTheDirectionMark) {
  CanFrame f;
  f.id = 0x110;
  f.dlc = 8;
  f.data = {0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77};
  f.timestamp_ns = 1436509052'249713'123;  // nanoseconds are cut to microseconds
  EXPECT_EQ(line_of(f, CanDirection::kRx), "(1436509052.249713) can0 110#0011223344556677 R");
  f.id = 0x7;
  f.dlc = 2;
  f.data = {0xAB, 0xCD};
  f.timestamp_ns = 50'000'000;
  EXPECT_EQ(line_of(f, CanDirection::kTx, "vcan1"), "(0000000000.050000) vcan1 007#ABCD T");
  f.dlc = 0;
  EXPECT_EQ(line_of(f, CanDirection::kRx), "(0000000000.050000) can0 007# R");
  f.id = 0x1ABCDEF;  // extended: 8 digits
  f.dlc = 1;
  EXPECT_EQ(line_of(f, CanDirection::kRx), "(0000000000.050000) can0 01ABCDEF#AB R");
}

TEST(CandumpLog, ParsesWhatItWritesBackToTheSameFrame) {
  for (uint32_t id : {0x000u, 0x110u, 0x7FFu, 0x12345678u}) {
    for (uint8_t dlc = 0; dlc <= 8; ++dlc) {
      CanFrame f = frame(id, 12'345'678'000, static_cast<uint8_t>(id + dlc));
      f.dlc = dlc;
      for (size_t i = dlc; i < 8; ++i) f.data[i] = 0;
      const CanDirection d = dlc % 2 ? CanDirection::kTx : CanDirection::kRx;
      CandumpRecord r;
      std::string error;
      ASSERT_TRUE(parse_candump_line(line_of(f, d), r, &error)) << error;
      EXPECT_EQ(r.frame.id, f.id);
      EXPECT_EQ(r.frame.dlc, f.dlc);
      EXPECT_EQ(r.frame.data, f.data);
      EXPECT_EQ(r.frame.timestamp_ns, f.timestamp_ns);
      EXPECT_EQ(r.direction, d);
      EXPECT_EQ(r.interface, "can0");
    }
  }
  // A plain candump -L line (no mark) is a received frame; lower-case hex is read too.
  CandumpRecord r;
  ASSERT_TRUE(parse_candump_line("(1436509052.249713) can0 1a0#deadbeef", r, nullptr));
  EXPECT_EQ(r.direction, CanDirection::kRx);
  EXPECT_EQ(r.frame.id, 0x1A0u);
  EXPECT_EQ(r.frame.dlc, 4);
  EXPECT_EQ(r.frame.data[0], 0xDE);
}

TEST(CandumpLog, RefusesMalformedLinesSayingWhatWasExpected) {
  const std::pair<const char*, const char*> cases[] = {
      {"", "expected '('"},
      {"1436509052.249713 can0 110#00", "expected '('"},
      {"(1436509052.2497) can0 110#00", "6 digits of microseconds"},
      {"(14365x9052.249713) can0 110#00", "bad time stamp"},
      {"(1436509052.249713)can0 110#00", "expected a space"},
      {"(1436509052.249713) can0", "expected the interface name and then the frame"},
      {"(1436509052.249713) can0 110-00", "expected a frame ID#DATA"},
      {"(1436509052.249713) can0 1100#00", "expected 3 hex digits"},
      {"(1436509052.249713) can0 11G#00", "not hexadecimal"},
      {"(1436509052.249713) can0 800#00", "out of range"},
      {"(1436509052.249713) can0 110#001", "pairs of hex digits"},
      {"(1436509052.249713) can0 110#001122334455667788", "0 to 8 bytes"},
      {"(1436509052.249713) can0 110#00ZZ", "not hexadecimal"},
      {"(1436509052.249713) can0 110#R", "remote and CAN FD frames are not supported"},
      {"(1436509052.249713) can0 110##1", "remote and CAN FD frames are not supported"},
      {"(1436509052.249713) can0 110#00 X", "expected R (received) or T (sent)"},
  };
  for (const auto& [line, expected] : cases) {
    CandumpRecord r;
    std::string error;
    EXPECT_FALSE(parse_candump_line(line, r, &error)) << line;
    EXPECT_NE(error.find(expected), std::string::npos) << line << " -> " << error;
  }
}

TEST(Recorder, WritesCanLogFramesIndexConfigAndAManifestWithEveryFilesCrc) {
  const std::string dir = fresh_dir("layout");
  FakeBus bus;
  FakeCamera cam(32, 24);
  RecordingCounts counts;
  {
    Recorder recorder(options_for(dir));
    CanBus& rbus = recorder.record(bus);
    StereoCamera& rcam = recorder.record(cam);
    recorder.start();
    StereoFrame out;
    std::array<CanFrame, 8> rx{};
    for (int cycle = 0; cycle < 3; ++cycle) {
      const int64_t now = 1'000'000'000 + cycle * 50'000'000;
      bus.arrive(frame(0x110, now - 5'000'000, static_cast<uint8_t>(cycle)));
      rbus.service(now);
      EXPECT_EQ(rbus.read(rx), 1u);
      cam.capture(now - 20'000'000, static_cast<uint64_t>(cycle));
      ASSERT_TRUE(rcam.latest(out));
      EXPECT_TRUE(rbus.write(frame(0x210, now, 0x40)));
    }
    EXPECT_EQ(bus.written, 3u);  // passed through
    counts = recorder.finish();
  }
  EXPECT_EQ(counts.can_rx, 3u);
  EXPECT_EQ(counts.can_tx, 3u);
  EXPECT_EQ(counts.frames_written, 3u);
  EXPECT_EQ(counts.can_dropped + counts.frames_dropped, 0u);

  EXPECT_EQ(slurp(dir + "/can.log"),
            "(0000000000.995000) can0 110#0001020304050607 R\n"
            "(0000000001.000000) can0 210#4041424344454647 T\n"
            "(0000000001.045000) can0 110#0102030405060708 R\n"
            "(0000000001.050000) can0 210#4041424344454647 T\n"
            "(0000000001.095000) can0 110#0203040506070809 R\n"
            "(0000000001.100000) can0 210#4041424344454647 T\n");
  EXPECT_EQ(slurp(dir + "/frames/index.csv"),
            "sequence,timestamp_ns,read_ns,left,right\n"
            "1,980000000,1000000000,000001-left.png,000001-right.png\n"
            "2,1030000000,1050000000,000002-left.png,000002-right.png\n"
            "3,1080000000,1100000000,000003-left.png,000003-right.png\n");
  EXPECT_EQ(slurp(dir + "/config.toml"), "[can]\nuri = \"sim\"\n");
  // The PNG holds the pair exactly (lossless).
  const cv::Mat left = cv::imread(dir + "/frames/000003-left.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(left.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(left, cam.left_, cv::NORM_INF), 0.0);

  const auto manifest = nlohmann::json::parse(slurp(dir + "/manifest.json"));
  EXPECT_EQ(manifest["format"], "scooterd-recording");
  EXPECT_EQ(manifest["version"], 1);
  EXPECT_EQ(manifest["start_time_ns"], 1'000'000'000);
  EXPECT_EQ(manifest["end_time_ns"], 1'100'000'000);
  EXPECT_EQ(manifest["frame_width"], 32);
  EXPECT_EQ(manifest["counts"]["frames_written"], 3);
  EXPECT_EQ(manifest["counts"]["frames_dropped"], 0);
  size_t listed = 0;
  for (const auto& [name, entry] : manifest["files"].items()) {
    const std::vector<uint8_t> bytes = rt::read_file(dir + "/" + name);
    EXPECT_EQ(entry["bytes"], bytes.size()) << name;
    char crc[16];
    std::snprintf(crc, sizeof(crc), "%08x", rt::crc32(bytes));
    EXPECT_EQ(entry["crc32"], crc) << name;
    ++listed;
  }
  EXPECT_EQ(listed, 3u + 6u);  // can.log, config.toml, index.csv and three pairs
}

TEST(Recorder, RefusesADirectoryThatHoldsSomethingAndBadOptions) {
  const std::string dir = fresh_dir("occupied");
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/keep") << "x";
  try {
    Recorder recorder(options_for(dir));
    FAIL() << "an occupied directory was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("exists and is not empty"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(dir), std::string::npos) << e.what();
  }
  RecorderOptions bad = options_for(fresh_dir("bad"));
  bad.png_compression = 12;
  EXPECT_THROW(
      {
        try {
          Recorder r(bad);
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find("expected 0..9"), std::string::npos);
          throw;
        }
      },
      std::runtime_error);
  bad = options_for(fresh_dir("bad2"));
  bad.can_interface = "can 0";
  EXPECT_THROW(Recorder r(bad), std::runtime_error);
}

TEST(Recorder, AFullQueueDropsAndCountsAndNeverBlocks) {
  const std::string dir = fresh_dir("full");
  RecorderOptions o = options_for(dir);
  o.can_queue_frames = 16;
  o.frame_slots = 2;
  FakeBus bus;
  FakeCamera cam(16, 8);
  Recorder recorder(o);
  CanBus& rbus = recorder.record(bus);
  StereoCamera& rcam = recorder.record(cam);
  // The writer has not started: nothing is taken off the queues, as when it falls behind.
  rbus.service(0);
  for (int i = 0; i < 40; ++i) EXPECT_TRUE(rbus.write(frame(0x210, i, 0)));  // never refused
  StereoFrame out;
  for (int i = 0; i < 5; ++i) {
    cam.capture(i, static_cast<uint64_t>(i));
    EXPECT_TRUE(rcam.latest(out));  // the loop still gets every pair
  }
  EXPECT_EQ(bus.written, 40u);
  EXPECT_FALSE(recorder.has_room(1));
  const RecordingCounts before = recorder.counts();
  EXPECT_EQ(before.can_dropped, 40u - 16u);
  EXPECT_EQ(before.frames_dropped, 3u);
  recorder.start();
  const RecordingCounts c = recorder.finish();
  EXPECT_EQ(c.can_tx, 16u);
  EXPECT_EQ(c.can_dropped, 24u);
  EXPECT_EQ(c.frames_written, 2u);
  EXPECT_EQ(c.frames_dropped, 3u);
  const auto manifest = nlohmann::json::parse(slurp(dir + "/manifest.json"));
  EXPECT_EQ(manifest["counts"]["can_dropped"], 24);
  EXPECT_EQ(manifest["counts"]["frames_dropped"], 3);
}

TEST(Recorder, TheLoopSideAllocatesNothing) {
  const std::string dir = fresh_dir("alloc");
  FakeBus bus;
  FakeCamera cam(64, 48);
  Recorder recorder(options_for(dir));
  CanBus& rbus = recorder.record(bus);
  StereoCamera& rcam = recorder.record(cam);
  recorder.start();
  StereoFrame out;
  out.left.create(48, 64, CV_8UC1);
  out.right.create(48, 64, CV_8UC1);
  std::array<CanFrame, 16> rx{};
  for (int cycle = 0; cycle < 200; ++cycle) {
    const int64_t now = cycle * 50'000'000LL;
    for (int k = 0; k < 4; ++k) bus.arrive(frame(0x110 + k % 2, now, static_cast<uint8_t>(k)));
    cam.capture(now, static_cast<uint64_t>(cycle));
    scooter::test::ExpectNoAllocations guard("recording one cycle");
    rbus.service(now);
    (void)rbus.read(rx);
    (void)rcam.latest(out);
    (void)rbus.write(frame(0x210, now, 1));
    (void)recorder.has_room(64);
  }
  const RecordingCounts c = recorder.finish();
  EXPECT_EQ(c.can_rx, 800u - c.can_dropped);
  EXPECT_GT(c.frames_written, 0u);
}

}  // namespace
}  // namespace scooter::drivers
