// Replaying can.log (see replay_can_bus.hpp).
#include "drivers/replay/replay_can_bus.hpp"

#include <algorithm>

#include "drivers/candump_log.hpp"
#include "drivers/replay/recording.hpp"

namespace scooter::drivers::replay {

ReplayCanBus::ReplayCanBus(const std::string& directory) {
  const Recording recording(directory);
  start_ns_ = recording.start_time_ns();
  end_ns_ = recording.end_time_ns();
  CandumpRecord record;
  std::string error;
  uint64_t tx = 0;
  const auto reserve = [&](std::size_t bytes) {
    // The manifest's count, bounded by what the file can hold (a line is at least 20 bytes).
    frames_.reserve(std::min<uint64_t>(recording.can_rx(), bytes / 20));
  };
  recording.read_lines(
      "can.log",
      [&](uint64_t line_number, std::string_view line) {
        if (!parse_candump_line(line, record, &error)) {
          throw RecordingError(recording.where() + "can.log line " + std::to_string(line_number) +
                               ": " + error + ": '" + std::string(line) + "'");
        }
        if (record.direction == CanDirection::kTx) {
          ++tx;
          return;
        }
        record.frame.timestamp_ns -= recording.can_log_time_offset_ns();  // the loop's time
        frames_.push_back(record.frame);
      },
      reserve);
  if (frames_.size() != recording.can_rx() || tx != recording.can_tx()) {
    throw RecordingError(recording.where() + "can.log has " + std::to_string(frames_.size()) +
                         " received and " + std::to_string(tx) +
                         " sent frames, the manifest says " + std::to_string(recording.can_rx()) +
                         " and " + std::to_string(recording.can_tx()));
  }
}

void ReplayCanBus::service(int64_t now_ns) {
  if (!started_) {
    started_ = true;
    offset_ns_ = now_ns - start_ns_;
  }
  now_ns_ = now_ns;
}

size_t ReplayCanBus::read(std::span<CanFrame> out) {
  if (!started_) return 0;
  size_t n = 0;
  while (n < out.size() && next_ < frames_.size() &&
         frames_[next_].timestamp_ns + offset_ns_ <= now_ns_) {
    out[n] = frames_[next_++];
    out[n].timestamp_ns += offset_ns_;
    ++n;
  }
  stats_.rx_frames += n;
  return n;
}

bool ReplayCanBus::write(const CanFrame&) {
  ++stats_.tx_frames;
  return true;
}

}  // namespace scooter::drivers::replay
