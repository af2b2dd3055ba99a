// The SocketCAN backend through its seam, against the fake kernel CAN socket: opening
// (filters, options, errors), filtered delivery, timestamps, overflow, error frames to
// bus state, ENOBUFS, bounded reads under a flood, link loss and interface removal.
#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/socketcan/socketcan_bus.hpp"
#include "fake_socketcan_kernel.hpp"

namespace scooter::drivers {
namespace {

using socketcan::SocketCanBus;
using socketcan::SocketCanOptions;
using testing::FakeCall;
using testing::FakeSocketCanKernel;
using testing::make_can_frame;
using testing::make_error_frame;

constexpr int64_t kMs = 1'000'000;

SocketCanOptions options(std::vector<uint32_t> ids = {0x110, 0x111}) {
  SocketCanOptions o;
  o.interface = "can0";
  o.rx_ids = std::move(ids);
  return o;
}

class CanSocketCan : public ::testing::Test {
 protected:
  void SetUp() override {
    kernel_.add_interface("can0", 3);
    kernel_.add_interface("can1", 4);
  }
  // The socket the driver opened (exactly one is open).
  FakeSocketCanKernel::Socket& driver_socket() {
    const auto fds = kernel_.open_sockets();
    EXPECT_EQ(fds.size(), 1u);
    return kernel_.socket_state(fds.at(0));
  }
  std::vector<CanFrame> read_all(SocketCanBus& bus) {
    std::vector<CanFrame> frames(256);
    frames.resize(bus.read(frames));
    return frames;
  }
  std::string open_error(const SocketCanOptions& o) {
    try {
      SocketCanBus bus(o, kernel_);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "(no error)";
  }

  FakeSocketCanKernel kernel_;
};

TEST_F(CanSocketCan, OpensANonBlockingBoundSocketWithFiltersErrorMaskAndOptions) {
  SocketCanBus bus(options(), kernel_);
  const auto& s = driver_socket();
  EXPECT_TRUE(s.nonblocking);
  EXPECT_EQ(s.ifindex, 3);
  ASSERT_EQ(s.filters.size(), 2u);
  EXPECT_EQ(s.filters[0].can_id, 0x110u);
  EXPECT_EQ(s.filters[1].can_id, 0x111u);
  EXPECT_NE(s.error_mask & CAN_ERR_BUSOFF, 0u);
  EXPECT_NE(s.error_mask & CAN_ERR_CRTL, 0u);
  EXPECT_NE(s.error_mask & CAN_ERR_RESTARTED, 0u);
  EXPECT_TRUE(s.timestamps);
  EXPECT_TRUE(s.rxq_ovfl);
  EXPECT_EQ(bus.state(), BusState::kOk);
}

TEST_F(CanSocketCan, KernelFiltersDeliverOnlyTheConfiguredIds) {
  SocketCanBus bus(options(), kernel_);
  kernel_.deliver("can0", make_can_frame(0x110, {1, 2, 3, 4, 5, 6, 7, 8}));
  kernel_.deliver("can0", make_can_frame(0x123, {9}));
  kernel_.deliver("can0", make_can_frame(0x111 | CAN_EFF_FLAG, {9}));  // extended, same bits
  kernel_.deliver("can0", make_can_frame(0x111 | CAN_RTR_FLAG, {}));   // remote request
  kernel_.deliver("can1", make_can_frame(0x111, {9}));                 // other interface
  kernel_.deliver("can0", make_can_frame(0x111, {0xAB, 0xCD}));
  const auto frames = read_all(bus);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].id, 0x110u);
  EXPECT_EQ(frames[0].dlc, 8);
  EXPECT_EQ(frames[0].data[7], 8);
  EXPECT_EQ(frames[1].id, 0x111u);
  EXPECT_EQ(frames[1].dlc, 2);
  EXPECT_EQ(frames[1].data[1], 0xCD);
  EXPECT_EQ(frames[1].data[2], 0);
  EXPECT_EQ(bus.stats().rx_frames, 2u);
  EXPECT_EQ(kernel_.blocking_waits, 0u);
}

TEST_F(CanSocketCan, WithoutIdsEveryStandardFrameArrivesAndOthersAreMalformed) {
  SocketCanBus bus(options({}), kernel_);
  kernel_.deliver("can0", make_can_frame(0x7FF, {1}));
  kernel_.deliver("can0", make_can_frame(0x12345 | CAN_EFF_FLAG, {1}));
  const auto frames = read_all(bus);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].id, 0x7FFu);
  EXPECT_EQ(bus.stats().malformed, 1u);
}

TEST_F(CanSocketCan, ReceiveTimestampsComeFromSoTimestampOnTheMonotonicClock) {
  SocketCanBus bus(options(), kernel_);
  kernel_.monotonic_ns = 5'000 * kMs;
  kernel_.deliver("can0", make_can_frame(0x110, {1}));
  kernel_.monotonic_ns = 5'003 * kMs;
  kernel_.deliver("can0", make_can_frame(0x111, {2}));
  kernel_.monotonic_ns = 5'020 * kMs;  // read well after arrival
  const auto frames = read_all(bus);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_NEAR(frames[0].timestamp_ns, 5'000 * kMs, 1000);  // microsecond resolution
  EXPECT_NEAR(frames[1].timestamp_ns, 5'003 * kMs, 1000);
}

TEST_F(CanSocketCan, QueueOverflowIsCountedFromRxqOvfl) {
  SocketCanBus bus(options(), kernel_);
  driver_socket().rx_capacity = 4;
  for (int i = 0; i < 10; ++i) kernel_.deliver("can0", make_can_frame(0x110, {1}));
  EXPECT_EQ(read_all(bus).size(), 4u);
  EXPECT_EQ(bus.stats().rx_dropped, 0u);  // the kernel reports drops with later frames
  kernel_.deliver("can0", make_can_frame(0x110, {2}));
  EXPECT_EQ(read_all(bus).size(), 1u);
  EXPECT_EQ(bus.stats().rx_dropped, 6u);
  // The counter is cumulative: it is not counted twice.
  kernel_.deliver("can0", make_can_frame(0x110, {3}));
  EXPECT_EQ(read_all(bus).size(), 1u);
  EXPECT_EQ(bus.stats().rx_dropped, 6u);
}

TEST_F(CanSocketCan, ErrorFramesBecomeBusState) {
  SocketCanBus bus(options(), kernel_);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING));
  read_all(bus);
  EXPECT_EQ(bus.state(), BusState::kErrorWarning);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE));
  read_all(bus);
  EXPECT_EQ(bus.state(), BusState::kErrorPassive);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_BUSOFF));
  read_all(bus);
  EXPECT_EQ(bus.state(), BusState::kBusOff);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_RESTARTED));
  read_all(bus);
  EXPECT_EQ(bus.state(), BusState::kOk);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE));
  kernel_.deliver("can0", make_error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE));
  read_all(bus);
  EXPECT_EQ(bus.state(), BusState::kOk);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_PROT | CAN_ERR_BUSERROR));
  kernel_.deliver("can0", make_error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW));
  const auto frames = read_all(bus);
  EXPECT_TRUE(frames.empty());  // error frames are not data
  EXPECT_EQ(bus.state(), BusState::kOk);
  EXPECT_EQ(bus.stats().bus_errors, 8u);
  EXPECT_EQ(bus.stats().rx_dropped, 1u);  // the controller's overflow
}

TEST_F(CanSocketCan, ErrorClassesOutsideTheMaskNeverArrive) {
  SocketCanBus bus(options(), kernel_);
  kernel_.deliver("can0", make_error_frame(CAN_ERR_LOSTARB));
  read_all(bus);
  EXPECT_EQ(bus.stats().bus_errors, 0u);
}

TEST_F(CanSocketCan, WritesSendTheFrameAndAFullQueueIsCountedNotWaitedFor) {
  SocketCanBus bus(options(), kernel_);
  kernel_.tx_capacity = 3;
  CanFrame f;
  f.id = 0x210;
  f.dlc = 8;
  f.data = {1, 2, 3, 4, 5, 6, 7, 8};
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(bus.write(f));
  EXPECT_FALSE(bus.write(f));  // ENOBUFS
  EXPECT_FALSE(bus.write(f));
  EXPECT_EQ(bus.stats().tx_frames, 3u);
  EXPECT_EQ(bus.stats().tx_dropped, 2u);
  const auto sent = kernel_.transmit("can0");
  ASSERT_EQ(sent.size(), 3u);
  EXPECT_EQ(sent[0].can_id, 0x210u);
  EXPECT_EQ(sent[0].len, 8);
  EXPECT_EQ(sent[0].data[7], 8);
  EXPECT_TRUE(bus.write(f));  // room again
  EXPECT_EQ(bus.state(), BusState::kOk);
}

TEST_F(CanSocketCan, WritesOfFramesOurProtocolCannotCarryAreRefused) {
  SocketCanBus bus(options(), kernel_);
  CanFrame f;
  f.id = 0x800;
  f.dlc = 8;
  EXPECT_FALSE(bus.write(f));
  f.id = 0x100;
  f.dlc = 9;
  EXPECT_FALSE(bus.write(f));
  EXPECT_EQ(bus.stats().tx_errors, 2u);
  EXPECT_TRUE(kernel_.transmit("can0").empty());
}

TEST_F(CanSocketCan, ReadsAreBoundedUnderAFlood) {
  SocketCanOptions o = options();
  o.max_messages_per_read = 32;
  SocketCanBus bus(o, kernel_);
  driver_socket().rx_capacity = 5000;
  for (int i = 0; i < 1000; ++i) kernel_.deliver("can0", make_can_frame(0x110, {1}));
  std::vector<CanFrame> out(16);
  EXPECT_EQ(bus.read(out), 16u);  // bounded by the caller's span
  // Error frames count against the bound too: a storm of them cannot stretch a read.
  for (int i = 0; i < 1000; ++i) {
    kernel_.deliver("can0", make_error_frame(CAN_ERR_PROT));
  }
  std::vector<CanFrame> big(4096);
  const size_t calls_before = kernel_.recvmsg_calls;
  EXPECT_EQ(bus.read(big), 32u);  // the remaining data frames are queued before the errors
  EXPECT_EQ(kernel_.recvmsg_calls - calls_before, 32u);
  for (int round = 0; round < 200; ++round) {
    const size_t before = kernel_.recvmsg_calls;
    bus.read(big);
    EXPECT_LE(kernel_.recvmsg_calls - before, 32u);
  }
  EXPECT_EQ(bus.stats().rx_frames, 1000u);
  EXPECT_EQ(bus.stats().bus_errors, 1000u);
}

TEST_F(CanSocketCan, LinkDownIsDisconnectedUntilFramesFlowAgain) {
  SocketCanBus bus(options(), kernel_);
  kernel_.set_link_down("can0");
  read_all(bus);
  EXPECT_EQ(bus.state(), BusState::kDisconnected);
  CanFrame f;
  f.id = 0x210;
  f.dlc = 8;
  EXPECT_FALSE(bus.write(f));  // ENETDOWN
  EXPECT_EQ(bus.stats().tx_errors, 1u);
  kernel_.set_link_up("can0");
  kernel_.deliver("can0", make_can_frame(0x110, {1}));
  EXPECT_EQ(read_all(bus).size(), 1u);
  EXPECT_EQ(bus.state(), BusState::kOk);
}

TEST_F(CanSocketCan, RemovedInterfaceIsReopenedWithBackoffFromService) {
  SocketCanOptions o = options();
  o.reopen_min_ns = 100 * kMs;
  o.reopen_max_ns = 400 * kMs;
  SocketCanBus bus(o, kernel_);
  kernel_.remove_interface("can0");
  read_all(bus);  // ENODEV
  EXPECT_EQ(bus.state(), BusState::kDisconnected);
  EXPECT_TRUE(kernel_.open_sockets().empty());  // the dead socket was closed
  CanFrame f;
  f.id = 0x210;
  f.dlc = 8;
  EXPECT_FALSE(bus.write(f));

  int64_t t = kernel_.monotonic_ns;
  bus.service(t + 50 * kMs);  // backoff not expired: no attempt
  EXPECT_TRUE(kernel_.open_sockets().empty());
  bus.service(t + 100 * kMs);  // attempt fails: no interface yet; next in 200 ms
  EXPECT_EQ(bus.state(), BusState::kDisconnected);
  EXPECT_TRUE(kernel_.open_sockets().empty());
  kernel_.add_interface("can0", 7);  // replugged with a new index
  bus.service(t + 250 * kMs);
  EXPECT_EQ(bus.state(), BusState::kDisconnected);
  bus.service(t + 300 * kMs);
  EXPECT_EQ(bus.state(), BusState::kOk);
  EXPECT_EQ(bus.stats().reconnects, 1u);
  EXPECT_EQ(driver_socket().ifindex, 7);
  kernel_.deliver("can0", make_can_frame(0x111, {4}));
  EXPECT_EQ(read_all(bus).size(), 1u);
}

TEST_F(CanSocketCan, StartUpErrorsNameTheInterfaceTheCallAndTheCause) {
  SocketCanOptions missing = options();
  missing.interface = "can7";
  std::string e = open_error(missing);
  EXPECT_NE(e.find("socketcan:can7"), std::string::npos) << e;
  EXPECT_NE(e.find("SIOCGIFINDEX"), std::string::npos) << e;
  EXPECT_NE(e.find("no interface 'can7'"), std::string::npos) << e;

  kernel_.has_can = false;
  e = open_error(options());
  EXPECT_NE(e.find("PF_CAN"), std::string::npos) << e;
  EXPECT_NE(e.find("no SocketCAN support"), std::string::npos) << e;
  kernel_.has_can = true;

  e = open_error(options({0x110, 0x800}));
  EXPECT_NE(e.find("0x800"), std::string::npos) << e;
  EXPECT_NE(e.find("11-bit"), std::string::npos) << e;

  SocketCanOptions long_name = options();
  long_name.interface = "a-very-long-interface-name";
  e = open_error(long_name);
  EXPECT_NE(e.find("interface name of 1 to 15"), std::string::npos) << e;

  kernel_.fail_next(FakeCall::kBind, EADDRINUSE);
  e = open_error(options());
  EXPECT_NE(e.find("bind(can0)"), std::string::npos) << e;
  kernel_.fail_next(FakeCall::kSetsockopt, ENOMEM);
  e = open_error(options());
  EXPECT_NE(e.find("CAN_RAW_FILTER"), std::string::npos) << e;
  EXPECT_TRUE(kernel_.open_sockets().empty());  // nothing leaks on failure
}

}  // namespace
}  // namespace scooter::drivers
