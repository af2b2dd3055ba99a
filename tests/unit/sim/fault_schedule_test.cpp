// The fault schedule of scooter-sim (--fault): parsing with clear errors, and what it does to
// the mock ECU's streams and the bus over time.
#include "sim/fault_schedule.hpp"

#include <gtest/gtest.h>

#include <string>

#include "drivers/can_protocol.hpp"
#include "sim/ground_truth.hpp"
#include "sim/plant.hpp"

namespace scooter::sim {
namespace {

TEST(FaultSchedule, ParsesEveryTargetAndMode) {
  const FaultEvent a = parse_fault("12:odometry:off:0.5");
  EXPECT_EQ(a.target, FaultEvent::Target::kOdometry);
  EXPECT_EQ(a.mode, StreamFault::kOff);
  EXPECT_DOUBLE_EQ(a.at_s, 12.0);
  EXPECT_DOUBLE_EQ(a.duration_s, 0.5);
  EXPECT_EQ(a.spec, "12:odometry:off:0.5");
  const FaultEvent b = parse_fault("20.25:head:stuck");
  EXPECT_EQ(b.target, FaultEvent::Target::kHeadState);
  EXPECT_EQ(b.mode, StreamFault::kStuck);
  EXPECT_DOUBLE_EQ(b.duration_s, 0.0);
  EXPECT_EQ(parse_fault("1:head:noisy").mode, StreamFault::kNoisy);
  EXPECT_EQ(parse_fault("5:ecu:fault:1").target, FaultEvent::Target::kEcu);
  EXPECT_EQ(parse_fault("30:bus:off:2").target, FaultEvent::Target::kBus);
}

TEST(FaultSchedule, BadSpecsNameTheFieldAndTheForm) {
  const struct {
    const char* spec;
    const char* says;
  } cases[] = {
      {"12:odometry", "wrong number of fields"},
      {"1:2:3:4:5", "wrong number of fields"},
      {"soon:odometry:off", "time 'soon' is not a time >= 0 s"},
      {"-1:odometry:off", "is not a time >= 0 s"},
      {"1:odometry:off:x", "duration 'x'"},
      {"1:wheel:off", "target 'wheel' is not odometry, head, ecu or bus"},
      {"1:odometry:late", "mode 'late' of a stream is not off, stuck or noisy"},
      {"1:ecu:off", "the ecu's mode is 'fault'"},
      {"1:bus:stuck", "the bus's mode is 'off'"},
  };
  for (const auto& c : cases) {
    try {
      parse_fault(c.spec);
      ADD_FAILURE() << c.spec << " was accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(c.says), std::string::npos) << what;
      EXPECT_NE(what.find(c.spec), std::string::npos) << what;
      EXPECT_NE(what.find("T:TARGET:MODE[:DURATION]"), std::string::npos) << what;
    }
  }
}

TEST(FaultSchedule, TurnsTheOdometryOffForItsDurationAndTheBusOffAndBack) {
  const World world = parse_world(R"(
name = "box"
[[wall]]
from = [0.0, 0.0]
to = [10.0, 0.0]
[robot]
start = [2.0, 2.0, 0.0]
[teach]
route = [[2.0, 2.0], [6.0, 2.0]]
)",
                                  "box");
  const GroundTruth truth(world, Phase::kTeach);
  Plant plant(PlantOptions{}, world.start, &truth);
  drivers::CanLoopbackHub hub(256);
  auto& listener = hub.add_endpoint();
  auto& ecu_bus = hub.add_endpoint();
  MockEcu ecu(plant, ecu_bus, MockEcuOptions{});
  const FaultSchedule schedule(
      {parse_fault("0.5:odometry:off:0.3"), parse_fault("1.2:bus:off:0.2")});
  drivers::CanReceiver receiver(drivers::CanIds{});
  std::array<drivers::CanFrame, 64> frames{};
  // Count ODOMETRY frames heard per 100 ms window.
  std::array<int, 20> heard{};
  for (int step = 0; step < 200; ++step) {  // 2 s at 10 ms
    const int64_t t = static_cast<int64_t>(step) * 10'000'000;
    schedule.apply(static_cast<double>(t) * 1e-9, ecu, hub);
    plant.step(0.01);
    ecu.publish(t);
    const size_t n = listener.read(frames);
    for (size_t i = 0; i < n; ++i) {
      const auto r = receiver.receive(frames[i]);
      if (std::holds_alternative<drivers::Odometry>(r.message)) ++heard[step / 10];
    }
  }
  for (int w = 0; w < 20; ++w) {
    const bool odometry_off = w >= 5 && w < 8;  // 0.5 s .. 0.8 s
    const bool bus_off = w >= 12 && w < 14;     // 1.2 s .. 1.4 s
    if (odometry_off || bus_off) {
      EXPECT_EQ(heard[w], 0) << "window " << w;
    } else {
      EXPECT_GE(heard[w], 8) << "window " << w;
    }
  }
  EXPECT_TRUE(hub.connected());
}

}  // namespace
}  // namespace scooter::sim
