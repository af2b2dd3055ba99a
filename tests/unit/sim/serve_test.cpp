// scooter-sim --serve's loop body on the in-process bus with a virtual time: fixed 10 ms steps
// that catch up after a late wake-up and drop (and count) what is too late, the ECU's rules
// through it, the simulated person in teach, no allocation per call; and the URI checks.
#include "sim/scooter_sim/serve.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdlib>
#include <string>
#include <variant>

#include "config/loader.hpp"
#include "drivers/can_protocol.hpp"
#include "drivers/mock/can_loopback.hpp"

long allocation_count();  // alloc_counter.cpp

namespace scooter::sim {
namespace {

constexpr int64_t kMs = 1'000'000;

World lab() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return load_world(std::string(dir != nullptr ? dir : ".") + "/sim/worlds/lab.toml");
}

std::string refusal(std::string (*parse)(std::string_view), std::string_view uri) {
  try {
    parse(uri);
  } catch (const ServeUsageError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ServeUris, AcceptsTheMockBusAndTheShmRingOnly) {
  EXPECT_EQ(serve_can_path("unix:/tmp/can.sock"), "/tmp/can.sock");
  EXPECT_EQ(serve_camera_name("shm:scooter"), "scooter");
  EXPECT_NE(refusal(serve_can_path, "socketcan:can0")
                .find("--can 'socketcan:can0': expected "
                      "unix:PATH"),
            std::string::npos);
  EXPECT_NE(refusal(serve_can_path, "unix:").find("expected unix:PATH"), std::string::npos);
  EXPECT_NE(refusal(serve_can_path, "unix:/" + std::string(200, 'x')).find("at most 107"),
            std::string::npos);
  EXPECT_NE(refusal(serve_camera_name, "v4l2").find("--camera 'v4l2': expected shm:NAME"),
            std::string::npos);
  EXPECT_NE(refusal(serve_camera_name, "shm:a/b").find("expected 1-64 characters"),
            std::string::npos);
}

class ServeScooterTest : public ::testing::Test {
 protected:
  ServeScooterTest()
      : world_(lab()),
        config_(config::load_config(config::ConfigSources{})),
        daemon_(hub_.add_endpoint()),
        ecu_bus_(hub_.add_endpoint()) {}

  // The daemon's side: the newest ODOMETRY.
  void drain() {
    std::array<drivers::CanFrame, 64> frames{};
    const size_t n = daemon_.read(frames);
    for (size_t i = 0; i < n; ++i) {
      auto r = receiver_.receive(frames[i]);
      if (auto* o = std::get_if<drivers::Odometry>(&r.message)) {
        odometry_ = *o;
        ++odometry_frames_;
      }
    }
  }

  World world_;
  config::Config config_;
  drivers::CanLoopbackHub hub_{1024};
  drivers::CanLoopbackEndpoint& daemon_;
  drivers::CanLoopbackEndpoint& ecu_bus_;
  drivers::CanEncoder encoder_;
  drivers::CanReceiver receiver_;
  drivers::Odometry odometry_;
  uint64_t odometry_frames_ = 0;
};

TEST_F(ServeScooterTest, CatchesUpAfterALateWakeUpAndDropsWhatIsTooLate) {
  ServeScooter scooter(world_, config_, ecu_bus_, ServeScooterOptions{});
  scooter.advance_to(5 * kMs);  // no step due yet
  EXPECT_EQ(scooter.status().steps, 0u);
  scooter.advance_to(10 * kMs);
  EXPECT_EQ(scooter.status().steps, 1u);
  scooter.advance_to(60 * kMs);  // woke 40 ms late: four steps made good
  EXPECT_EQ(scooter.status().steps, 6u);
  EXPECT_EQ(scooter.status().catch_up_steps, 4u);
  EXPECT_EQ(scooter.status().sim_time_ns, 60 * kMs);
  scooter.advance_to(10'000 * kMs);  // 9.94 s late: 20 steps run, the rest dropped
  EXPECT_EQ(scooter.status().steps, 26u);
  EXPECT_EQ(scooter.status().dropped_steps, 974u);
  EXPECT_EQ(scooter.status().sim_time_ns, 260 * kMs);
  scooter.advance_to(10'010 * kMs);  // back on time: one step
  EXPECT_EQ(scooter.status().steps, 27u);
  EXPECT_EQ(scooter.status().dropped_steps, 974u);
  drain();
  EXPECT_GT(odometry_frames_, 0u);
}

TEST_F(ServeScooterTest, DrivesOnDriveCommandsAndBrakesAfterTheTimeout) {
  ServeScooter scooter(world_, config_, ecu_bus_, ServeScooterOptions{});
  int64_t t = 0;
  const drivers::DriveCommand go{.speed_m_s = 0.3, .steering_rad = 0.0, .enable = true};
  for (; t < 3000 * kMs; t += 10 * kMs) {
    if (t % (50 * kMs) == 0) daemon_.write(encoder_(go));  // 20 Hz
    scooter.advance_to(t + 10 * kMs);
    drain();
  }
  EXPECT_TRUE(odometry_.drive_enabled);
  EXPECT_FALSE(odometry_.brake);
  EXPECT_NEAR(scooter.status().speed_mps, 0.3, 0.01);
  EXPECT_NEAR(odometry_.travel_m, 0.3 * (3.0 - 0.3 / (2 * 0.5)), 0.05);
  const int64_t last_command = t - 50 * kMs;
  int64_t brake_at = -1;
  for (; t < 4000 * kMs; t += 10 * kMs) {
    scooter.advance_to(t + 10 * kMs);
    drain();
    if (brake_at < 0 && odometry_.brake) brake_at = t + 10 * kMs;
  }
  EXPECT_GT(brake_at - last_command, 100 * kMs);
  EXPECT_LE(brake_at - last_command, 120 * kMs);
  EXPECT_EQ(scooter.status().speed_mps, 0.0);
  EXPECT_EQ(scooter.status().ecu.timeouts, 1u);
}

TEST_F(ServeScooterTest, TheSimulatedPersonDrivesTheRouteInTeachAndThenLetsGo) {
  ServeScooterOptions options;
  options.teach = true;
  ServeScooter scooter(world_, config_, ecu_bus_, options);
  const drivers::DriveCommand stay{.speed_m_s = 0.0, .enable = true, .brake = true};
  bool manual_seen = false;
  int64_t t = 0;
  for (; t < 120'000 * kMs && scooter.status().manual; t += 10 * kMs) {
    if (t % (50 * kMs) == 0) daemon_.write(encoder_(stay));  // ignored while the person drives
    scooter.advance_to(t + 10 * kMs);
    drain();
    manual_seen = manual_seen || odometry_.manual;
  }
  EXPECT_TRUE(manual_seen);
  EXPECT_TRUE(scooter.status().person_finished);
  EXPECT_FALSE(scooter.status().manual);
  EXPECT_GT(scooter.status().travel_m, 11.0);  // the lab route is about 12.4 m
  EXPECT_EQ(scooter.status().collisions, 0u);
  // Let go: drive commands are obeyed again.
  const drivers::DriveCommand go{.speed_m_s = 0.2, .enable = true};
  const double travel = scooter.status().travel_m;
  for (const int64_t end = t + 2000 * kMs; t < end; t += 10 * kMs) {
    if (t % (50 * kMs) == 0) daemon_.write(encoder_(go));
    scooter.advance_to(t + 10 * kMs);
    drain();
  }
  EXPECT_FALSE(odometry_.manual);
  EXPECT_GT(scooter.status().travel_m - travel, 0.2);
}

TEST_F(ServeScooterTest, AdvancingDoesNotAllocate) {
  ServeScooterOptions options;
  options.teach = true;
  ServeScooter scooter(world_, config_, ecu_bus_, options);
  scooter.advance_to(100 * kMs);  // warm-up
  const long before = allocation_count();
  for (int64_t t = 110 * kMs; t < 3000 * kMs; t += 10 * kMs) {
    if (t % (50 * kMs) == 0) daemon_.write(encoder_(drivers::HeadCommand{0.5, 1.0}));
    scooter.advance_to(t);
    if (t % (500 * kMs) == 0) scooter.advance_to(t + 150 * kMs);  // a late wake-up
  }
  EXPECT_EQ(allocation_count() - before, 0);
  EXPECT_GT(scooter.status().travel_m, 0.5);
}

}  // namespace
}  // namespace scooter::sim
