// The `replay:DIR` CAN backend: the received frames of a recording, each delivered once its
// time has come. The time base is set at the first service(now): the recording's start maps
// to that now, and delivered frames carry their recorded time stamp shifted the same way.
// The daemon's own sent frames (T in can.log) are not fed back; write() accepts and counts.
#pragma once

#include <string>
#include <vector>

#include "drivers/can_bus.hpp"

namespace scooter::drivers::replay {

class ReplayCanBus final : public CanBus {
 public:
  // Opens and checks the recording (manifest, CRC of can.log, every line). Start-up only:
  // throws RecordingError naming the file, line number and text of a bad line.
  explicit ReplayCanBus(const std::string& directory);

  size_t read(std::span<CanFrame> out) override;
  bool write(const CanFrame& frame) override;
  BusState state() const override { return BusState::kOk; }
  CanStats stats() const override { return stats_; }
  void service(int64_t now_ns) override;

  // Every recorded frame has been delivered.
  bool finished() const { return next_ == frames_.size(); }
  size_t frames() const { return frames_.size(); }
  // The recording's last loop time, in the replay's time (valid after the first service()).
  int64_t end_ns() const { return end_ns_ + offset_ns_; }
  bool started() const { return started_; }

 private:
  std::vector<CanFrame> frames_;  // received frames, in recorded order
  size_t next_ = 0;
  int64_t start_ns_ = 0;
  int64_t end_ns_ = 0;
  int64_t offset_ns_ = 0;
  int64_t now_ns_ = 0;
  bool started_ = false;
  CanStats stats_;
};

}  // namespace scooter::drivers::replay
