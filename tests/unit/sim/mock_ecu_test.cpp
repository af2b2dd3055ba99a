// The mock ECU obeys the CAN contract of DESIGN.md section 4: drives only on fresh valid
// commands, brakes within 100 ms after they stop, rejects bad frames, ignores commands in
// manual mode, and injects stream faults.
#include "sim/mock_ecu.hpp"

#include <gtest/gtest.h>

#include <array>
#include <variant>

#include "drivers/can_protocol.hpp"
#include "drivers/mock/can_loopback.hpp"

namespace scooter::sim {
namespace {

constexpr int64_t kMs = 1'000'000;

class MockEcuTest : public ::testing::Test {
 protected:
  MockEcuTest()
      : plant_(PlantOptions{}.noiseless(), Pose2{}, nullptr),
        daemon_(hub_.add_endpoint()),
        ecu_bus_(hub_.add_endpoint()),
        ecu_(plant_, ecu_bus_, MockEcuOptions{}) {}

  // 10 ms steps; the "daemon" sends a drive command every 50 ms while sending is on.
  void run_ms(int ms) {
    for (int i = 0; i < ms / 10; ++i) {
      if (sending && (t_ / kMs) % 50 == 0) daemon_.write(encoder_(command));
      ecu_.receive(t_);
      plant_.step(0.01);
      t_ += 10 * kMs;
      ecu_.publish(t_);
      drain();
    }
  }

  void drain() {
    std::array<drivers::CanFrame, 32> frames{};
    const size_t n = daemon_.read(frames);
    for (size_t i = 0; i < n; ++i) {
      auto r = receiver_.receive(frames[i]);
      if (auto* o = std::get_if<drivers::Odometry>(&r.message)) odometry = *o;
      if (std::holds_alternative<drivers::HeadState>(r.message)) ++head_frames;
      if (std::holds_alternative<drivers::Odometry>(r.message)) ++odometry_frames;
    }
  }

  Plant plant_;
  drivers::CanLoopbackHub hub_;
  drivers::CanLoopbackEndpoint& daemon_;
  drivers::CanLoopbackEndpoint& ecu_bus_;
  MockEcu ecu_;
  drivers::CanEncoder encoder_;
  drivers::CanReceiver receiver_;
  int64_t t_ = 0;

 public:
  bool sending = true;
  drivers::DriveCommand command{
      .speed_m_s = 0.5, .steering_rad = 0.0, .enable = true, .brake = false};
  drivers::Odometry odometry;
  int head_frames = 0;
  int odometry_frames = 0;
};

TEST_F(MockEcuTest, PublishesOdometryAndHeadStateAtOneHundredHertz) {
  sending = false;
  run_ms(1000);
  EXPECT_NEAR(odometry_frames, 100, 1);
  EXPECT_NEAR(head_frames, 100, 1);
}

TEST_F(MockEcuTest, DrivesOnValidCommandsAndOdometryGrows) {
  run_ms(3000);
  EXPECT_TRUE(ecu_.driving_enabled());
  EXPECT_GT(plant_.speed(), 0.4);
  EXPECT_NEAR(odometry.travel_m, plant_.travel(), 0.01);
  EXPECT_GT(odometry.travel_m, 0.8);
  EXPECT_TRUE(odometry.drive_enabled);
}

TEST_F(MockEcuTest, BrakesWithinOneHundredMillisecondsAfterTheLastCommand) {
  run_ms(3000);
  ASSERT_GT(plant_.speed(), 0.4);
  sending = false;
  run_ms(100);  // the last command is 50-100 ms old now
  run_ms(20);
  EXPECT_FALSE(ecu_.driving_enabled());
  EXPECT_TRUE(odometry.brake);
  EXPECT_EQ(ecu_.counts().timeouts, 1u);
  const double speed = plant_.speed();
  run_ms(200);
  EXPECT_LT(plant_.speed(), speed);  // decelerating
}

TEST_F(MockEcuTest, RejectsBadCrcWrongDlcAndRepeatedCounters) {
  sending = false;
  drivers::CanFrame good = encoder_(command);
  drivers::CanFrame bad_crc = good;
  bad_crc.data[7] ^= 0x5a;
  drivers::CanFrame short_frame = encoder_(command);
  short_frame.dlc = 6;
  daemon_.write(bad_crc);
  daemon_.write(short_frame);
  run_ms(300);
  EXPECT_EQ(ecu_.counts().rejected, 2u);
  EXPECT_FALSE(ecu_.driving_enabled());
  daemon_.write(good);
  daemon_.write(good);  // the same counter again
  run_ms(10);
  EXPECT_EQ(ecu_.counts().drive_commands, 1u);
  EXPECT_EQ(ecu_.counts().rejected, 3u);
}

TEST_F(MockEcuTest, IgnoresDriveCommandsInManualModeAndSetsTheManualBit) {
  ecu_.set_manual(true);
  ecu_.set_person_command(PersonCommand{.speed_mps = 0.0, .steer_rad = 0.0, .brake = true}, false);
  run_ms(2000);
  EXPECT_LT(plant_.speed(), 1e-6);
  EXPECT_TRUE(odometry.manual);
  EXPECT_FALSE(odometry.drive_enabled);
}

TEST_F(MockEcuTest, StuckAndOffStreamsAreInjected) {
  run_ms(2000);
  ecu_.set_fault(Stream::kOdometry, StreamFault::kStuck);
  const double stuck = odometry.travel_m;
  run_ms(500);
  EXPECT_DOUBLE_EQ(odometry.travel_m, stuck);
  EXPECT_GT(plant_.travel(), stuck + 0.1);
  ecu_.set_fault(Stream::kOdometry, StreamFault::kOff);
  const int frames = odometry_frames;
  run_ms(500);
  EXPECT_EQ(odometry_frames, frames);
  ecu_.set_fault(Stream::kOdometry, StreamFault::kNone);
  run_ms(100);
  EXPECT_GT(odometry_frames, frames);
  EXPECT_NEAR(odometry.travel_m, plant_.travel(), 0.01);
}

}  // namespace
}  // namespace scooter::sim
