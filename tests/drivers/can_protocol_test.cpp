// The CAN codec of DESIGN.md section 4: CRC check value, byte layout, round trips with
// wrap and saturation, and the receive checks (DLC, CRC, counter repeat and loss).
#include "drivers/can_protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <string_view>

namespace scooter::drivers {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(CanCrc, MatchesThePublishedSaeJ1850CheckValue) {
  constexpr std::string_view kCheck = "123456789";
  const auto* bytes = reinterpret_cast<const uint8_t*>(kCheck.data());
  EXPECT_EQ(crc8_sae_j1850({bytes, kCheck.size()}), 0x4B);
}

TEST(CanCrc, EmptyInputIsInitXorFinal) {
  // No bytes: 0xFF ^ 0xFF.
  EXPECT_EQ(crc8_sae_j1850({}), 0x00);
}

TEST(CanCrc, FrameCrcCoversBytesZeroToSixThenTheIdLowByte) {
  std::array<uint8_t, 8> data{1, 2, 3, 4, 5, 6, 7, 0xAA};
  const std::array<uint8_t, 8> message{1, 2, 3, 4, 5, 6, 7, 0x10};
  EXPECT_EQ(frame_crc(0x110, data), crc8_sae_j1850(message));
  // Byte 7 is not covered; the ID's high bits are not either.
  data[7] = 0x55;
  EXPECT_EQ(frame_crc(0x110, data), crc8_sae_j1850(message));
  EXPECT_EQ(frame_crc(0x710, data), crc8_sae_j1850(message));
  EXPECT_NE(frame_crc(0x111, data), crc8_sae_j1850(message));
}

TEST(CanCodec, OdometryByteLayoutIsLittleEndianWithFlagsInByteSix) {
  Odometry m;
  m.travel_m = 1.0;              // 10000 = 0x2710
  m.steering_rad = -1.0 * kDeg;  // -100 = 0xFF9C
  m.manual = true;
  m.brake = true;
  const CanFrame f = encode(m, 0x110, 9);
  EXPECT_EQ(f.id, 0x110u);
  EXPECT_EQ(f.dlc, 8);
  EXPECT_EQ(f.data[0], 0x10);
  EXPECT_EQ(f.data[1], 0x27);
  EXPECT_EQ(f.data[2], 0x00);
  EXPECT_EQ(f.data[3], 0x00);
  EXPECT_EQ(f.data[4], 0x9C);
  EXPECT_EQ(f.data[5], 0xFF);
  EXPECT_EQ(f.data[6], 0x50 | 9);  // bit4 manual, bit6 brake, counter 9
  EXPECT_EQ(f.data[7], frame_crc(0x110, f.data));
}

TEST(CanCodec, OdometryRoundTripsIncludingNegativeValues) {
  Odometry m;
  m.travel_m = -12.3456;
  m.steering_rad = 0.3;
  m.drive_enabled = true;
  m.ecu_fault = true;
  const Odometry back = decode_odometry(encode(m, 0x110, 0));
  EXPECT_NEAR(back.travel_m, m.travel_m, 0.5e-4);
  EXPECT_NEAR(back.steering_rad, m.steering_rad, 0.005 * kDeg);
  EXPECT_FALSE(back.manual);
  EXPECT_TRUE(back.drive_enabled);
  EXPECT_FALSE(back.brake);
  EXPECT_TRUE(back.ecu_fault);
}

TEST(CanCodec, OdometryTravelWrapsAndTheDeltaSeesThroughTheWrap) {
  constexpr double kMax = 2147483647 * 1e-4;  // largest travel the int32 carries
  Odometry before;
  before.travel_m = kMax - 0.0002;
  Odometry after;
  after.travel_m = kMax + 0.0003;  // 5 ticks later, past the wrap
  const Odometry a = decode_odometry(encode(before, 0x110, 0));
  const Odometry b = decode_odometry(encode(after, 0x110, 1));
  EXPECT_NEAR(a.travel_m, kMax - 0.0002, 1e-6);
  EXPECT_LT(b.travel_m, -214748.0);  // wrapped to the negative end
  EXPECT_NEAR(travel_delta_m(a.travel_m, b.travel_m), 0.0005, 1e-9);
  EXPECT_NEAR(travel_delta_m(b.travel_m, a.travel_m), -0.0005, 1e-9);
  // An ordinary step, and a value far beyond one turn of the counter.
  EXPECT_NEAR(travel_delta_m(1.0, 1.25), 0.25, 1e-9);
  Odometry far;
  far.travel_m = 3.0 * 429496.7296 + 1.5;  // three full wraps + 1.5 m
  EXPECT_NEAR(decode_odometry(encode(far, 0x110, 0)).travel_m, 1.5, 1e-6);
}

TEST(CanCodec, AnglesSaturateAtTheInt16Range) {
  Odometry m;
  m.steering_rad = 400.0 * kDeg;  // beyond +327.67 deg
  EXPECT_NEAR(decode_odometry(encode(m, 0x110, 0)).steering_rad, 327.67 * kDeg, 1e-9);
  m.steering_rad = -400.0 * kDeg;
  EXPECT_NEAR(decode_odometry(encode(m, 0x110, 0)).steering_rad, -327.68 * kDeg, 1e-9);
  m.steering_rad = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(decode_odometry(encode(m, 0x110, 0)).steering_rad, 0.0);
}

TEST(CanCodec, HeadStateRoundTrips) {
  HeadState m;
  m.pan_rad = -1.2;
  m.pan_rate_rad_s = 0.75;
  m.moving = true;
  m.at_limit = true;
  const CanFrame f = encode(m, 0x111, 3);
  EXPECT_EQ(f.data[5], 0);
  EXPECT_EQ(f.data[6], 3);  // high nibble 0
  const HeadState back = decode_head_state(f);
  EXPECT_NEAR(back.pan_rad, -1.2, 0.005 * kDeg);
  EXPECT_NEAR(back.pan_rate_rad_s, 0.75, 0.005 * kDeg);
  EXPECT_TRUE(back.moving);
  EXPECT_FALSE(back.fault);
  EXPECT_TRUE(back.at_limit);
}

TEST(CanCodec, DriveCommandRoundTripsAndSpeedSaturates) {
  DriveCommand m;
  m.speed_m_s = -0.5;
  m.steering_rad = 0.1;
  m.enable = true;
  m.brake = true;
  const CanFrame f = encode(m, 0x210, 15);
  EXPECT_EQ(f.data[0], 0x0C);  // -500 = 0xFE0C
  EXPECT_EQ(f.data[1], 0xFE);
  EXPECT_EQ(f.data[4], 0x03);
  const DriveCommand back = decode_drive_command(f);
  EXPECT_NEAR(back.speed_m_s, -0.5, 1e-9);
  EXPECT_NEAR(back.steering_rad, 0.1, 0.005 * kDeg);
  EXPECT_TRUE(back.enable);
  EXPECT_TRUE(back.brake);
  m.speed_m_s = 100.0;
  EXPECT_NEAR(decode_drive_command(encode(m, 0x210, 0)).speed_m_s, 32.767, 1e-9);
  m.speed_m_s = -100.0;
  EXPECT_NEAR(decode_drive_command(encode(m, 0x210, 0)).speed_m_s, -32.768, 1e-9);
}

TEST(CanCodec, HeadCommandRateIsUnsignedAndSaturates) {
  HeadCommand m;
  m.target_pan_rad = 0.5;
  m.max_rate_rad_s = 1.0;
  HeadCommand back = decode_head_command(encode(m, 0x211, 0));
  EXPECT_NEAR(back.target_pan_rad, 0.5, 0.005 * kDeg);
  EXPECT_NEAR(back.max_rate_rad_s, 1.0, 0.005 * kDeg);
  m.max_rate_rad_s = -1.0;
  EXPECT_EQ(decode_head_command(encode(m, 0x211, 0)).max_rate_rad_s, 0.0);
  m.max_rate_rad_s = 1000.0 * kDeg;  // beyond 655.35 deg/s
  back = decode_head_command(encode(m, 0x211, 0));
  EXPECT_NEAR(back.max_rate_rad_s, 655.35 * kDeg, 1e-9);
}

TEST(CanCodec, HeartbeatRoundTripsAndDeadlineMissesSaturate) {
  Heartbeat m;
  m.mode = HeartbeatMode::kRepeat;
  m.fault_bits = 0xA5;
  m.deadline_misses = 1234;
  auto back = decode_heartbeat(encode(m, 0x700, 2));
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->mode, HeartbeatMode::kRepeat);
  EXPECT_EQ(back->fault_bits, 0xA5);
  EXPECT_EQ(back->deadline_misses, 1234u);
  m.deadline_misses = 1'000'000;
  back = decode_heartbeat(encode(m, 0x700, 3));
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->deadline_misses, 65535u);
}

TEST(CanCodec, HeartbeatWithAnUnknownModeDoesNotDecode) {
  CanFrame f = encode(Heartbeat{}, 0x700, 0);
  f.data[0] = 7;
  EXPECT_FALSE(decode_heartbeat(f).has_value());
}

TEST(CanCodec, EncoderCountsPerIdModuloSixteen) {
  CanEncoder encoder;
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(alive_counter(encoder(DriveCommand{})), i % 16);
    if (i % 2 == 0) {
      EXPECT_EQ(alive_counter(encoder(Heartbeat{})), (i / 2) % 16);
    }
  }
  CanIds ids;
  ids.drive_command = 0x321;
  EXPECT_EQ(CanEncoder(ids)(DriveCommand{}).id, 0x321u);
}

CanFrame odometry_frame(uint8_t counter) {
  return encode(Odometry{}, 0x110, counter);
}

TEST(CanRxChecker, AcceptsConsecutiveCountersAcrossTheWrap) {
  RxChecker checker(0x110);
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(checker.check(odometry_frame(static_cast<uint8_t>((i + 10) % 16))),
              RxVerdict::kAccepted);
  }
  EXPECT_EQ(checker.counts().accepted, 40u);
  EXPECT_EQ(checker.counts().lost, 0u);
}

TEST(CanRxChecker, RejectsAndCountsWrongDlc) {
  RxChecker checker(0x110);
  CanFrame f = odometry_frame(0);
  f.dlc = 7;
  EXPECT_EQ(checker.check(f), RxVerdict::kWrongDlc);
  f.dlc = 0;
  EXPECT_EQ(checker.check(f), RxVerdict::kWrongDlc);
  EXPECT_EQ(checker.counts().wrong_dlc, 2u);
  EXPECT_EQ(checker.counts().accepted, 0u);
}

TEST(CanRxChecker, RejectsAndCountsBadCrc) {
  RxChecker checker(0x110);
  CanFrame f = odometry_frame(0);
  f.data[2] ^= 0x01;  // one flipped payload bit
  EXPECT_EQ(checker.check(f), RxVerdict::kBadCrc);
  CanFrame g = odometry_frame(1);
  g.id = 0x111;  // a frame whose CRC was made for another ID
  EXPECT_EQ(checker.check(g), RxVerdict::kBadCrc);
  EXPECT_EQ(checker.counts().bad_crc, 2u);
}

TEST(CanRxChecker, RejectsARepeatedCounterAndKeepsTheLastGoodOne) {
  RxChecker checker(0x110);
  EXPECT_EQ(checker.check(odometry_frame(4)), RxVerdict::kAccepted);
  EXPECT_EQ(checker.check(odometry_frame(4)), RxVerdict::kRepeatedCounter);
  EXPECT_EQ(checker.check(odometry_frame(4)), RxVerdict::kRepeatedCounter);
  EXPECT_EQ(checker.check(odometry_frame(5)), RxVerdict::kAccepted);
  EXPECT_EQ(checker.counts().repeated_counter, 2u);
  EXPECT_EQ(checker.counts().lost, 0u);
}

TEST(CanRxChecker, CountsSkippedCountersAsLossButAccepts) {
  RxChecker checker(0x110);
  EXPECT_EQ(checker.check(odometry_frame(14)), RxVerdict::kAccepted);
  EXPECT_EQ(checker.check(odometry_frame(2)), RxVerdict::kAccepted);  // 15, 0, 1 missing
  EXPECT_EQ(checker.check(odometry_frame(3)), RxVerdict::kAccepted);
  EXPECT_EQ(checker.check(odometry_frame(10)), RxVerdict::kAccepted);  // 4..9 missing
  EXPECT_EQ(checker.counts().lost, 9u);
  EXPECT_EQ(checker.counts().accepted, 4u);
}

TEST(CanRxChecker, ResetAcceptsAnyCounterAgain) {
  RxChecker checker(0x110);
  ASSERT_EQ(checker.check(odometry_frame(6)), RxVerdict::kAccepted);
  checker.reset();
  EXPECT_EQ(checker.check(odometry_frame(6)), RxVerdict::kAccepted);
  EXPECT_EQ(checker.counts().lost, 0u);
}

TEST(CanReceiver, DecodesEveryMessageAndKeepsTheTimestamp) {
  CanEncoder encoder;
  CanReceiver receiver;
  Odometry odometry;
  odometry.travel_m = 2.5;
  CanFrame f = encoder(odometry);
  f.timestamp_ns = 42;
  ReceivedMessage r = receiver.receive(f);
  ASSERT_TRUE(std::holds_alternative<Odometry>(r.message));
  EXPECT_NEAR(std::get<Odometry>(r.message).travel_m, 2.5, 1e-6);
  EXPECT_EQ(r.timestamp_ns, 42);
  EXPECT_TRUE(std::holds_alternative<HeadState>(receiver.receive(encoder(HeadState{})).message));
  EXPECT_TRUE(
      std::holds_alternative<DriveCommand>(receiver.receive(encoder(DriveCommand{})).message));
  EXPECT_TRUE(
      std::holds_alternative<HeadCommand>(receiver.receive(encoder(HeadCommand{})).message));
  EXPECT_TRUE(std::holds_alternative<Heartbeat>(receiver.receive(encoder(Heartbeat{})).message));
  EXPECT_EQ(receiver.counts().rejected(), 0u);
}

TEST(CanReceiver, CountsUnknownIdsShortFramesAndBadModes) {
  CanReceiver receiver;
  CanFrame unknown = encode(Odometry{}, 0x123, 0);
  EXPECT_TRUE(std::holds_alternative<std::monostate>(receiver.receive(unknown).message));
  CanFrame short_frame = encode(HeadState{}, 0x111, 0);
  short_frame.dlc = 4;
  EXPECT_TRUE(std::holds_alternative<std::monostate>(receiver.receive(short_frame).message));
  CanFrame bad_mode = encode(Heartbeat{}, 0x700, 0);
  bad_mode.data[0] = 9;
  bad_mode.data[7] = frame_crc(0x700, bad_mode.data);
  EXPECT_TRUE(std::holds_alternative<std::monostate>(receiver.receive(bad_mode).message));
  const CanReceiverCounts c = receiver.counts();
  EXPECT_EQ(c.unknown_id, 1u);
  EXPECT_EQ(c.head_state.wrong_dlc, 1u);
  EXPECT_EQ(c.bad_value, 1u);
  EXPECT_EQ(c.rejected(), 3u);
}

TEST(CanReceiver, UsesConfiguredIds) {
  CanIds ids;
  ids.odometry = 0x180;
  CanReceiver receiver(ids);
  CanEncoder encoder(ids);
  EXPECT_TRUE(std::holds_alternative<Odometry>(receiver.receive(encoder(Odometry{})).message));
  EXPECT_TRUE(std::holds_alternative<std::monostate>(
      receiver.receive(encode(Odometry{}, 0x110, 0)).message));
  EXPECT_EQ(receiver.counts().unknown_id, 1u);
}

}  // namespace
}  // namespace scooter::drivers
