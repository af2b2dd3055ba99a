// The simulated scooter's ECU and pan head on the CAN bus (DESIGN.md section 4): publishes
// ODOMETRY and HEAD_STATE at 100 Hz of simulation time, obeys DRIVE_COMMAND and HEAD_COMMAND
// with the same checks a real receiver makes (DLC, CRC, repeated counter), the 100 ms command
// timeout, the brake and manual-mode rules; and injects faults as PX4's simulated sensors do:
// a stream off, stuck at its last value, or noisier.
#pragma once

#include <array>
#include <cstdint>

#include "drivers/can_bus.hpp"
#include "drivers/can_protocol.hpp"
#include "sim/person.hpp"
#include "sim/plant.hpp"
#include "sim/random.hpp"

namespace scooter::sim {

struct MockEcuOptions {
  drivers::CanIds ids;
  int64_t publish_period_ns = 10'000'000;    // 100 Hz
  int64_t command_timeout_ns = 100'000'000;  // DESIGN.md section 4
  double noisy_travel_sigma_m = 0.002;       // extra noise of a kNoisy odometry stream
  double noisy_angle_sigma_rad = 0.01;       // extra noise of kNoisy steering / pan
  uint64_t seed = 1;
};

enum class Stream : uint8_t { kOdometry, kHeadState };
enum class StreamFault : uint8_t { kNone, kOff, kStuck, kNoisy };

const char* to_string(StreamFault fault);

struct MockEcuCounts {
  uint64_t drive_commands = 0;  // accepted DRIVE_COMMANDs
  uint64_t head_commands = 0;
  uint64_t rejected = 0;  // wrong DLC, bad CRC or repeated counter
  uint64_t timeouts = 0;  // times the command timeout made it brake
  uint64_t published = 0;
};

class MockEcu {
 public:
  MockEcu(Plant& plant, drivers::CanBus& bus, const MockEcuOptions& options);

  // A person drives (ODOMETRY manual bit set): drive commands are ignored and the person's
  // are applied; the head still follows HEAD_COMMAND unless the person's pan is given.
  void set_manual(bool manual) { manual_ = manual; }
  void set_person_command(const PersonCommand& command, bool person_pans);

  void set_fault(Stream stream, StreamFault fault);
  void set_ecu_fault(bool fault) { ecu_fault_ = fault; }

  // Reads the bus and commands the plant; call before Plant::step().
  void receive(int64_t now_ns);
  // Publishes the streams when due; call after Plant::step().
  void publish(int64_t now_ns);

  bool driving_enabled() const { return drive_enabled_; }
  const MockEcuCounts& counts() const { return counts_; }
  // The last valid drive command (for tests and ground truth).
  const drivers::DriveCommand& last_drive() const { return last_drive_; }

 private:
  Plant& plant_;
  drivers::CanBus& bus_;
  MockEcuOptions options_;
  Rng rng_;
  drivers::CanEncoder encoder_;
  drivers::RxChecker drive_checker_;
  drivers::RxChecker head_checker_;
  std::array<drivers::CanFrame, 64> rx_{};
  bool manual_ = false;
  bool ecu_fault_ = false;
  PersonCommand person_{};
  bool person_pans_ = false;
  drivers::DriveCommand last_drive_{};
  int64_t last_drive_ns_ = INT64_MIN / 2;
  bool drive_enabled_ = false;
  bool timed_out_ = true;
  std::array<StreamFault, 2> faults_{StreamFault::kNone, StreamFault::kNone};
  drivers::Odometry stuck_odometry_{};
  drivers::HeadState stuck_head_{};
  int64_t next_publish_ns_ = INT64_MIN;
  MockEcuCounts counts_;
};

}  // namespace scooter::sim
