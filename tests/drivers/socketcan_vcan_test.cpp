// The real socketcan backend on a virtual CAN interface (vcan0), where the kernel has CAN.
// Exits 77 (skipped), saying why, when the kernel has no SocketCAN or vcan0 cannot be had.
#include <linux/can.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <thread>
#include <vector>

#include "drivers/can_protocol.hpp"
#include "drivers/socketcan/socketcan_bus.hpp"

namespace {

constexpr int kSkip = 77;

int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

int main() {
  using namespace scooter::drivers;
  const int probe = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (probe < 0) {
    std::printf("SKIP: this kernel has no SocketCAN (socket(PF_CAN, SOCK_RAW, CAN_RAW): %s)\n",
                std::strerror(errno));
    return kSkip;
  }
  close(probe);
  bool created = false;
  if (if_nametoindex("vcan0") == 0) {
    if (std::system("ip link add dev vcan0 type vcan 2>&1 && ip link set up vcan0 2>&1") != 0) {
      std::printf(
          "SKIP: no vcan0 and `ip link add dev vcan0 type vcan` failed "
          "(needs CAP_NET_ADMIN and the vcan module)\n");
      return kSkip;
    }
    created = true;
  }
  int failures = 0;
  try {
    socketcan::SocketCanOptions reader_options;
    reader_options.interface = "vcan0";
    reader_options.rx_ids = {0x110};
    socketcan::SocketCanBus reader(reader_options);
    socketcan::SocketCanOptions writer_options;
    writer_options.interface = "vcan0";
    socketcan::SocketCanBus writer(writer_options);

    CanEncoder encoder;
    Odometry odometry;
    odometry.travel_m = 3.25;
    const int64_t before = now_ns();
    if (!writer.write(encode(HeadState{}, 0x111, 0))) ++failures;  // filtered out at reader
    if (!writer.write(encoder(odometry))) ++failures;
    std::vector<CanFrame> frames(8);
    size_t n = 0;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (n == 0 && std::chrono::steady_clock::now() < end) {
      n = reader.read(frames);
      if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    CanReceiver receiver;
    if (n != 1 || frames[0].id != 0x110) {
      std::printf("FAIL: expected exactly the ODOMETRY frame, got %zu frames\n", n);
      ++failures;
    } else {
      const auto m = receiver.receive(frames[0]);
      const auto* got = std::get_if<Odometry>(&m.message);
      if (got == nullptr || std::abs(got->travel_m - 3.25) > 1e-6) {
        std::printf("FAIL: ODOMETRY did not decode to 3.25 m\n");
        ++failures;
      }
      if (frames[0].timestamp_ns < before - 1'000'000'000 ||
          frames[0].timestamp_ns > now_ns() + 1'000'000'000) {
        std::printf("FAIL: receive timestamp is not on the monotonic clock\n");
        ++failures;
      }
    }
    if (reader.state() != BusState::kOk) ++failures;
  } catch (const std::exception& e) {
    std::printf("FAIL: %s\n", e.what());
    ++failures;
  }
  if (created && std::system("ip link del dev vcan0") != 0) {
    std::printf("warning: could not remove vcan0\n");
  }
  std::printf("%s\n", failures == 0 ? "PASS" : "FAIL");
  return failures == 0 ? 0 : 1;
}
