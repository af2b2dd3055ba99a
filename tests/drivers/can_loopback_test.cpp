#include "drivers/mock/can_loopback.hpp"

#include <gtest/gtest.h>

#include <array>

namespace scooter::drivers {
namespace {

CanFrame frame(uint32_t id, uint8_t first) {
  CanFrame f;
  f.id = id;
  f.dlc = 8;
  f.data[0] = first;
  return f;
}

TEST(CanLoopback, DeliversToEveryOtherEndpointButNotTheSender) {
  CanLoopbackHub hub;
  auto& a = hub.add_endpoint();
  auto& b = hub.add_endpoint();
  auto& c = hub.add_endpoint();
  ASSERT_TRUE(a.write(frame(0x110, 7)));
  std::array<CanFrame, 4> out{};
  EXPECT_EQ(a.read(out), 0u);
  ASSERT_EQ(b.read(out), 1u);
  EXPECT_EQ(out[0].id, 0x110u);
  EXPECT_EQ(out[0].data[0], 7);
  EXPECT_EQ(c.read(out), 1u);
  EXPECT_EQ(a.stats().tx_frames, 1u);
  EXPECT_EQ(b.stats().rx_frames, 1u);
}

TEST(CanLoopback, KeepsOrderAndBoundsEachRead) {
  CanLoopbackHub hub;
  auto& a = hub.add_endpoint();
  auto& b = hub.add_endpoint();
  for (uint8_t i = 0; i < 5; ++i) a.write(frame(0x200, i));
  std::array<CanFrame, 3> out{};
  ASSERT_EQ(b.read(out), 3u);
  EXPECT_EQ(out[2].data[0], 2);
  ASSERT_EQ(b.read(out), 2u);
  EXPECT_EQ(out[0].data[0], 3);
  EXPECT_EQ(out[1].data[0], 4);
}

TEST(CanLoopback, AFullReceiverDropsAndCounts) {
  CanLoopbackHub hub(4);
  auto& a = hub.add_endpoint();
  auto& b = hub.add_endpoint();
  for (uint8_t i = 0; i < 10; ++i) a.write(frame(0x200, i));
  EXPECT_EQ(b.pending(), 4u);
  EXPECT_EQ(b.stats().rx_dropped, 6u);
  std::array<CanFrame, 8> out{};
  ASSERT_EQ(b.read(out), 4u);
  EXPECT_EQ(out[0].data[0], 0);  // the oldest are kept, the newest dropped
}

TEST(CanLoopback, DisconnectedBusRefusesWritesAndReportsItsState) {
  CanLoopbackHub hub;
  auto& a = hub.add_endpoint();
  auto& b = hub.add_endpoint();
  hub.set_connected(false);
  EXPECT_EQ(a.state(), BusState::kDisconnected);
  EXPECT_FALSE(a.write(frame(0x210, 1)));
  EXPECT_EQ(a.stats().tx_errors, 1u);
  EXPECT_EQ(b.pending(), 0u);
  hub.set_connected(true);
  EXPECT_EQ(a.state(), BusState::kOk);
  EXPECT_TRUE(a.write(frame(0x210, 1)));
  EXPECT_EQ(b.pending(), 1u);
}

}  // namespace
}  // namespace scooter::drivers
