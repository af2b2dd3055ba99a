// The mock CAN bus in one process: a CanBroker on its thread and unix:PATH clients.
// Forwarding to others only, wrong-size messages, clients leaving and joining, a slow
// client, reconnecting after a broker restart, and the open_can_bus factory.
#include <gtest/gtest.h>
#include <linux/can.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/can_protocol.hpp"
#include "drivers/mock/can_broker.hpp"
#include "drivers/mock/can_unix.hpp"

namespace scooter::drivers {
namespace {

using mock::CanBroker;
using mock::UnixCanBus;
using mock::UnixCanOptions;

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Polls `done` (which may read buses) until it holds or a generous deadline passes.
bool eventually(const std::function<bool()>& done,
                std::chrono::seconds limit = std::chrono::seconds(10)) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

// Reads whatever arrived into `into`.
void drain(CanBus& bus, std::vector<CanFrame>& into) {
  std::vector<CanFrame> buffer(64);
  size_t n = 0;
  while ((n = bus.read(buffer)) > 0) into.insert(into.end(), buffer.begin(), buffer.begin() + n);
}

class CanMockBus : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/scooter-can-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    path_ = dir_ + "/bus.sock";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::unique_ptr<UnixCanBus> client(std::vector<uint32_t> ids = {}) {
    UnixCanOptions o;
    o.path = path_;
    o.rx_ids = std::move(ids);
    o.reconnect_min_ns = 10'000'000;
    o.reconnect_max_ns = 40'000'000;
    return std::make_unique<UnixCanBus>(o);
  }
  // A raw SEQPACKET peer, to send what a well-behaved client would not.
  int raw_peer() {
    const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::strncpy(address.sun_path, path_.c_str(), sizeof(address.sun_path) - 1);
    EXPECT_EQ(connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)), 0);
    return fd;
  }
  bool wait_clients(CanBroker& broker, uint64_t n) {
    return eventually([&] { return broker.stats().clients_connected == n; });
  }

  std::string dir_;
  std::string path_;
};

CanFrame frame(uint32_t id, uint8_t first) {
  CanFrame f;
  f.id = id;
  f.dlc = 8;
  f.data = {first, 1, 2, 3, 4, 5, 6, 7};
  return f;
}

TEST_F(CanMockBus, ForwardsEachFrameToEveryOtherClientButNotTheSender) {
  CanBroker broker(path_);
  broker.start();
  auto a = client();
  auto b = client();
  auto c = client();
  ASSERT_TRUE(wait_clients(broker, 3));
  for (uint8_t i = 0; i < 10; ++i) ASSERT_TRUE(a->write(frame(0x210, i)));
  std::vector<CanFrame> at_a, at_b, at_c;
  ASSERT_TRUE(eventually([&] {
    drain(*b, at_b);
    drain(*c, at_c);
    return at_b.size() == 10 && at_c.size() == 10;
  }));
  drain(*a, at_a);
  EXPECT_TRUE(at_a.empty());
  for (uint8_t i = 0; i < 10; ++i) {
    EXPECT_EQ(at_b[i].id, 0x210u);
    EXPECT_EQ(at_b[i].data[0], i);  // in order
    EXPECT_EQ(at_c[i].data[7], 7);
  }
  const int64_t now = monotonic_ns();
  EXPECT_LE(at_b.back().timestamp_ns, now);
  EXPECT_GT(at_b.back().timestamp_ns, now - 10'000'000'000);
  EXPECT_EQ(broker.stats().frames_received, 10u);
  EXPECT_EQ(broker.stats().frames_forwarded, 20u);
  EXPECT_EQ(a->stats().tx_frames, 10u);
  EXPECT_EQ(b->stats().rx_frames, 10u);
}

TEST_F(CanMockBus, CarriesProtocolFramesIntact) {
  CanBroker broker(path_);
  broker.start();
  auto ecu = client();
  auto daemon = client();
  ASSERT_TRUE(wait_clients(broker, 2));
  CanEncoder encoder;
  Odometry odometry;
  odometry.travel_m = 12.3456;
  odometry.manual = true;
  ASSERT_TRUE(ecu->write(encoder(odometry)));
  std::vector<CanFrame> got;
  ASSERT_TRUE(eventually([&] {
    drain(*daemon, got);
    return !got.empty();
  }));
  CanReceiver receiver;
  const ReceivedMessage m = receiver.receive(got[0]);
  ASSERT_TRUE(std::holds_alternative<Odometry>(m.message));
  EXPECT_NEAR(std::get<Odometry>(m.message).travel_m, 12.3456, 1e-6);
  EXPECT_TRUE(std::get<Odometry>(m.message).manual);
}

TEST_F(CanMockBus, MessagesThatAreNot16BytesAreDroppedAndCounted) {
  CanBroker broker(path_);
  broker.start();
  auto b = client();
  const int peer = raw_peer();
  ASSERT_TRUE(wait_clients(broker, 2));
  const std::vector<uint8_t> junk(20, 0xEE);
  ASSERT_EQ(send(peer, junk.data(), 3, 0), 3);
  ASSERT_EQ(send(peer, junk.data(), 20, 0), 20);
  ASSERT_EQ(send(peer, junk.data(), 0, 0), 0);
  can_frame good{};
  good.can_id = 0x111;
  good.len = 8;
  good.data[0] = 0x42;
  ASSERT_EQ(send(peer, &good, sizeof(good), 0), 16);
  std::vector<CanFrame> got;
  ASSERT_TRUE(eventually([&] {
    drain(*b, got);
    return !got.empty();
  }));
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].id, 0x111u);
  EXPECT_EQ(got[0].data[0], 0x42);
  EXPECT_EQ(broker.stats().malformed, 3u);
  EXPECT_EQ(broker.stats().clients_connected, 2u);  // the empty message did not end the peer
  close(peer);
}

TEST_F(CanMockBus, ClientMalformedFramesAreCountedByTheClient) {
  CanBroker broker(path_);
  broker.start();
  auto b = client();
  const int peer = raw_peer();
  ASSERT_TRUE(wait_clients(broker, 2));
  can_frame extended{};
  extended.can_id = 0x1234 | CAN_EFF_FLAG;
  extended.len = 8;
  can_frame too_long{};
  too_long.can_id = 0x100;
  too_long.len = 12;
  ASSERT_EQ(send(peer, &extended, sizeof(extended), 0), 16);
  ASSERT_EQ(send(peer, &too_long, sizeof(too_long), 0), 16);
  ASSERT_TRUE(eventually([&] {
    std::vector<CanFrame> got;
    drain(*b, got);
    EXPECT_TRUE(got.empty());
    return b->stats().malformed == 2;
  }));
  close(peer);
}

TEST_F(CanMockBus, SurvivesClientsLeavingAndJoining) {
  CanBroker broker(path_);
  broker.start();
  auto a = client();
  auto b = client();
  ASSERT_TRUE(wait_clients(broker, 2));
  b.reset();  // leaves
  ASSERT_TRUE(wait_clients(broker, 1));
  EXPECT_TRUE(a->write(frame(0x210, 1)));  // nobody to hear it: fine
  ASSERT_TRUE(eventually([&] { return broker.stats().frames_received == 1; }));
  auto c = client();
  ASSERT_TRUE(wait_clients(broker, 2));
  EXPECT_TRUE(a->write(frame(0x210, 2)));
  EXPECT_TRUE(c->write(frame(0x110, 3)));
  std::vector<CanFrame> at_a, at_c;
  ASSERT_TRUE(eventually([&] {
    drain(*a, at_a);
    drain(*c, at_c);
    return at_a.size() == 1 && at_c.size() == 1;
  }));
  EXPECT_EQ(at_c[0].data[0], 2);  // only what was sent after it joined
  EXPECT_EQ(at_a[0].data[0], 3);
  EXPECT_EQ(broker.stats().clients_accepted, 3u);
  EXPECT_EQ(a->state(), BusState::kOk);
}

TEST_F(CanMockBus, ASlowClientLosesFramesButNeverStallsTheOthers) {
  CanBroker broker(path_);
  broker.start();
  auto sender = client();
  auto reader = client();
  auto sleeper = client();  // never reads
  ASSERT_TRUE(wait_clients(broker, 3));
  std::vector<CanFrame> got;
  for (int batch = 0; batch < 20; ++batch) {
    for (int i = 0; i < 100; ++i) sender->write(frame(0x110, static_cast<uint8_t>(i)));
    const uint64_t sent = sender->stats().tx_frames;
    ASSERT_TRUE(eventually([&] {
      drain(*reader, got);
      return got.size() == sent;
    })) << "batch "
        << batch << ": " << got.size() << " of " << sent;
  }
  EXPECT_GT(sender->stats().tx_frames, 0u);
  EXPECT_GT(broker.stats().dropped, 0u);  // the sleeper's queue filled up
  EXPECT_EQ(reader->stats().rx_dropped, 0u);
}

TEST_F(CanMockBus, ReadsAreBoundedPerCall) {
  CanBroker broker(path_);
  broker.start();
  auto sender = client();
  UnixCanOptions o;
  o.path = path_;
  o.max_messages_per_read = 8;
  UnixCanBus reader(o);
  ASSERT_TRUE(wait_clients(broker, 2));
  for (int i = 0; i < 50; ++i) sender->write(frame(0x110, static_cast<uint8_t>(i)));
  ASSERT_TRUE(eventually([&] { return broker.stats().frames_forwarded == 50; }));
  std::vector<CanFrame> big(100);
  EXPECT_EQ(reader.read(big), 8u);
  std::vector<CanFrame> small(3);
  EXPECT_EQ(reader.read(small), 3u);
}

TEST_F(CanMockBus, SoftwareFilterKeepsOnlyTheConfiguredIds) {
  CanBroker broker(path_);
  broker.start();
  auto sender = client();
  auto reader = client({0x110});
  ASSERT_TRUE(wait_clients(broker, 2));
  sender->write(frame(0x111, 1));
  sender->write(frame(0x110, 2));
  std::vector<CanFrame> got;
  ASSERT_TRUE(eventually([&] {
    drain(*reader, got);
    return !got.empty();
  }));
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].id, 0x110u);
}

TEST_F(CanMockBus, ClientSeesBrokerLossAsDisconnectedAndReconnectsByItself) {
  auto broker = std::make_unique<CanBroker>(path_);
  broker->start();
  auto a = client();
  EXPECT_EQ(a->state(), BusState::kOk);
  broker.reset();  // the broker goes away
  ASSERT_TRUE(eventually([&] {
    std::vector<CanFrame> got;
    drain(*a, got);
    a->service(monotonic_ns());
    return a->state() == BusState::kDisconnected;
  }));
  EXPECT_FALSE(a->write(frame(0x210, 1)));
  EXPECT_GE(a->stats().tx_errors, 1u);

  broker = std::make_unique<CanBroker>(path_);  // restarted at the same path
  broker->start();
  ASSERT_TRUE(eventually([&] {
    a->service(monotonic_ns());
    return a->state() == BusState::kOk;
  }));
  EXPECT_EQ(a->stats().reconnects, 1u);
  auto b = client();
  ASSERT_TRUE(wait_clients(*broker, 2));
  EXPECT_TRUE(a->write(frame(0x210, 9)));
  std::vector<CanFrame> got;
  ASSERT_TRUE(eventually([&] {
    drain(*b, got);
    return !got.empty();
  }));
  EXPECT_EQ(got[0].data[0], 9);
}

TEST_F(CanMockBus, AWriteOnlyClientNoticesTheBrokerLossInService) {
  auto broker = std::make_unique<CanBroker>(path_);
  broker->start();
  auto a = client();
  ASSERT_TRUE(wait_clients(*broker, 1));
  broker.reset();
  ASSERT_TRUE(eventually([&] {
    a->service(monotonic_ns());  // no read() at all
    return a->state() == BusState::kDisconnected;
  }));
}

TEST_F(CanMockBus, BrokerCanBeStoppedAndStartedAgain) {
  CanBroker broker(path_);
  broker.start();
  broker.stop();
  broker.start();
  auto a = client();
  auto b = client();
  ASSERT_TRUE(wait_clients(broker, 2));
  ASSERT_TRUE(a->write(frame(0x210, 5)));
  std::vector<CanFrame> got;
  ASSERT_TRUE(eventually([&] {
    drain(*b, got);
    return !got.empty();
  }));
}

TEST_F(CanMockBus, ClientStartedBeforeTheBrokerConnectsWhenItAppears) {
  auto a = client();
  EXPECT_EQ(a->state(), BusState::kDisconnected);
  a->service(monotonic_ns());
  EXPECT_EQ(a->state(), BusState::kDisconnected);
  CanBroker broker(path_);
  broker.start();
  ASSERT_TRUE(eventually([&] {
    a->service(monotonic_ns());
    return a->state() == BusState::kOk;
  }));
  EXPECT_EQ(a->stats().reconnects, 0u);  // a first connection is not a reconnect
}

TEST_F(CanMockBus, BrokerReplacesAStaleSocketButNotALiveBrokerOrAFile) {
  {
    // A stale socket file: bound, then its owner vanished without unlinking.
    const int fd = socket(AF_UNIX, SOCK_SEQPACKET, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::strncpy(address.sun_path, path_.c_str(), sizeof(address.sun_path) - 1);
    ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)), 0);
    close(fd);
  }
  CanBroker broker(path_);
  broker.start();
  try {
    CanBroker second(path_);
    ADD_FAILURE() << "a second broker at a live path must be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path_), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("another broker"), std::string::npos) << e.what();
  }
  const std::string file = dir_ + "/plain-file";
  std::ofstream(file) << "x";
  try {
    CanBroker third(file);
    ADD_FAILURE() << "a regular file must not be replaced";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not a socket"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(std::filesystem::exists(file));
}

TEST_F(CanMockBus, FactoryOpensUnixAndNamesWhatIsWrongWithABadUri) {
  CanBroker broker(path_);
  broker.start();
  auto bus = open_can_bus("unix:" + path_);
  EXPECT_EQ(bus->state(), BusState::kOk);

  auto message = [](const std::string& uri) -> std::string {
    try {
      open_can_bus(uri);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "(no error)";
  };
  std::string e = message("vcan:can0");
  EXPECT_NE(e.find("'vcan:can0'"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown scheme 'vcan'"), std::string::npos) << e;
  EXPECT_NE(e.find("expected socketcan:IF, unix:PATH or replay:DIR"), std::string::npos) << e;
  e = message("unix:");
  EXPECT_NE(e.find("expected a socket path"), std::string::npos) << e;
  e = message("socketcan:");
  EXPECT_NE(e.find("expected an interface"), std::string::npos) << e;
  e = message("unix:/" + std::string(200, 'x'));
  EXPECT_NE(e.find("1 to 107 characters"), std::string::npos) << e;
}

}  // namespace
}  // namespace scooter::drivers
