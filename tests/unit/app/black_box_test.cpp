// The black box: the ring keeps the newest cycles in order, a FAULT entry freezes it for the
// writer thread (once per entry; a second while the first is unwritten is counted), and the
// files are JSON lines written to the state directory with only the newest few kept.
#include "app/black_box.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/unit/app/daemon_fixture.hpp"

namespace scooter::app {
namespace {

namespace fs = std::filesystem;

BlackBoxRecord cycle(uint64_t i) {
  BlackBoxRecord r;
  r.cycle = i;
  r.time_ns = static_cast<int64_t>(i) * 50'000'000;
  return r;
}

TEST(BlackBox, KeepsTheNewestCyclesOldestFirstAndFreezesOnePendingDump) {
  BlackBox box(3);
  for (uint64_t i = 0; i < 5; ++i) box.record(cycle(i));
  EXPECT_EQ(box.pending(), nullptr);
  BlackBoxDump header;
  header.cycle = 4;
  ASSERT_TRUE(box.trigger(header));
  const BlackBoxDump* dump = box.pending();
  ASSERT_NE(dump, nullptr);
  ASSERT_EQ(dump->count, 3u);
  EXPECT_EQ(dump->records[0].cycle, 2u);
  EXPECT_EQ(dump->records[2].cycle, 4u);
  box.record(cycle(5));  // the loop goes on; the frozen dump does not change
  EXPECT_FALSE(box.trigger(header));
  EXPECT_EQ(box.skipped(), 1u);
  EXPECT_EQ(dump->records[2].cycle, 4u);
  box.done();
  EXPECT_EQ(box.pending(), nullptr);
  EXPECT_TRUE(box.trigger(header));
  EXPECT_EQ(box.pending()->records[2].cycle, 5u);
  EXPECT_EQ(box.dumps(), 2u);

  BlackBox off(0);
  off.record(cycle(1));
  EXPECT_FALSE(off.trigger(header));
  EXPECT_EQ(off.pending(), nullptr);
}

class BlackBoxDaemon : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/scooter-black-box-test-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  static DaemonOptions options() {
    DaemonOptions o = test::test_options();
    o.black_box_records = 20;  // 1 s at 20 Hz
    return o;
  }
  // The ECU falls silent: odometry stale, FAULT latched; then it comes back and is reset.
  void fault_and_reset(test::DaemonFixture& f) {
    f.ecu_alive = false;
    f.cycles(5);
    ASSERT_EQ(f.daemon().mode(), Mode::kFault);
    f.ecu_alive = true;
    f.cycles(3);
    f.daemon().submit({.kind = DaemonCommand::Kind::kReset, .id = 1});
    f.cycles(3);
    CommandResult r;
    while (f.daemon().next_result(r)) {
    }
    ASSERT_EQ(f.daemon().mode(), Mode::kIdle);
  }
  fs::path dir_;
};

TEST_F(BlackBoxDaemon, EveryFaultEntryFreezesTheLastSecondWhichIsWrittenAsJsonLines) {
  test::DaemonFixture f(options());
  f.daemon().request_booted();
  f.cycles(40);
  EXPECT_EQ(f.daemon().black_box().pending(), nullptr) << "no fault, no dump";
  fault_and_reset(f);
  const BlackBoxDump* dump = f.daemon().black_box().pending();
  ASSERT_NE(dump, nullptr);
  EXPECT_EQ(dump->mode, Mode::kFault);
  EXPECT_EQ(dump->cause, Health::kOdometryStale);
  ASSERT_EQ(dump->count, 20u);
  EXPECT_EQ(dump->records[19].mode, Mode::kFault);  // the entry cycle is the newest
  EXPECT_EQ(dump->records[19].cycle, dump->cycle);
  EXPECT_EQ(dump->records[0].mode, Mode::kIdle);
  EXPECT_TRUE(dump->records[19].brake);
  for (size_t i = 1; i < dump->count; ++i) {
    EXPECT_EQ(dump->records[i].cycle, dump->records[i - 1].cycle + 1);
    EXPECT_GT(dump->records[i].time_ns, dump->records[i - 1].time_ns);
  }
  EXPECT_GE(dump->records[19].stage_ns[0], 0) << "sense ran and was timed";

  const std::vector<std::string>& stages = f.daemon().stage_names();
  EXPECT_THAT(stages, ::testing::ElementsAre("sense", "predict", "control", "actuate"));
  const std::string state = (dir_ / "state").string();  // created by the writer
  const std::string first = write_black_box(*dump, stages, state, 2);
  f.daemon().black_box().done();
  std::ifstream in(first);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  const auto header = nlohmann::json::parse(line);
  EXPECT_EQ(header["black_box"], 1);
  EXPECT_EQ(header["mode"], "FAULT");
  EXPECT_EQ(header["cause"], "odometry stale");
  EXPECT_EQ(header["records"], 20);
  EXPECT_EQ(header["stages"].size(), 4u);
  size_t lines = 0;
  nlohmann::json last;
  while (std::getline(in, line)) {
    last = nlohmann::json::parse(line);
    ++lines;
  }
  EXPECT_EQ(lines, 20u);
  EXPECT_EQ(last["mode"], "FAULT");
  EXPECT_EQ(last["drive"]["brake"], true);
  EXPECT_TRUE(last["stage_ms"].contains("actuate"));
  EXPECT_TRUE(last["pose"].is_array());

  // Two more faults: three files written, the newest two kept.
  std::vector<std::string> files = {first};
  for (int i = 0; i < 2; ++i) {
    fault_and_reset(f);
    const BlackBoxDump* next = f.daemon().black_box().pending();
    ASSERT_NE(next, nullptr);
    files.push_back(write_black_box(*next, stages, state, 2));
    f.daemon().black_box().done();
  }
  EXPECT_EQ(f.daemon().black_box().dumps(), 3u);
  EXPECT_FALSE(fs::exists(files[0]));
  EXPECT_TRUE(fs::exists(files[1]));
  EXPECT_TRUE(fs::exists(files[2]));
  size_t kept = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(state)) ++kept;
  EXPECT_EQ(kept, 2u);
}

TEST_F(BlackBoxDaemon, AnUnwritableDirectoryIsAnErrorNamingIt) {
  BlackBox box(2);
  box.record(cycle(1));
  ASSERT_TRUE(box.trigger(BlackBoxDump{}));
  std::ofstream(dir_ / "file") << "not a directory";
  const std::string bad = (dir_ / "file" / "state").string();
  try {
    write_black_box(*box.pending(), {}, bad, 5);
    FAIL() << "wrote into a file";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(bad));
  }
}

}  // namespace
}  // namespace scooter::app
