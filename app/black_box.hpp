// The black box (DESIGN.md section 10, issue 8 item 1): the loop keeps the key state of its
// last few seconds of cycles in a preallocated ring; on every entry into FAULT or ESTOP it
// copies the ring into a preallocated dump (no allocation, no I/O), and an ordinary thread
// writes that dump to the state directory as JSON lines, atomically, keeping the newest few.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "app/health.hpp"

namespace scooter::app {

inline constexpr std::size_t kBlackBoxStages = 8;

// One cycle, as it ended.
struct BlackBoxRecord {
  uint64_t cycle = 0;
  int64_t time_ns = 0;  // the cycle's wake-up
  Mode mode = Mode::kBoot;
  uint32_t health_bits = 0;
  Action action = Action::kNone;
  Health cause = Health::kOdometryStale;
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;  // the pose estimate
  double covariance_trace = 0.0;                 // of its x, y, theta block
  double pan_rad = 0.0;                          // the head's reported pan
  double travel_m = 0.0;                         // odometry since start
  int64_t odometry_age_ns = -1;                  // -1: none yet
  double speed_m_s = 0.0, steering_rad = 0.0;    // DRIVE_COMMAND sent
  bool enable = false, brake = true;
  double target_pan_rad = 0.0;  // HEAD_COMMAND sent
  double cross_track_m = 0.0;
  uint64_t map_points = 0;
  bool deadline_missed = false;
  std::array<int64_t, kBlackBoxStages> stage_ns{};  // -1: not run (skipped, or no such stage)
};

// What the loop froze at a FAULT or ESTOP entry: the records oldest first.
struct BlackBoxDump {
  uint64_t cycle = 0;
  int64_t time_ns = 0;
  Mode mode = Mode::kFault;
  Health cause = Health::kOdometryStale;
  uint32_t health_bits = 0;
  int64_t period_ns = 0;
  std::vector<BlackBoxRecord> records;  // preallocated to the ring's capacity
  std::size_t count = 0;
};

class BlackBox {
 public:
  // capacity 0: off (record and trigger do nothing). Start-up only (allocates).
  explicit BlackBox(std::size_t capacity);

  std::size_t capacity() const { return ring_.size(); }

  // The loop's thread, allocation-free: one cycle into the ring (the oldest goes).
  void record(const BlackBoxRecord& r);
  // The loop's thread, allocation-free: freezes the ring into the dump for the writer. False
  // (and counted as skipped) when the writer has not finished the previous dump yet.
  bool trigger(const BlackBoxDump& header);

  // Any one other thread: the frozen dump, or nullptr; done() hands it back to the loop.
  const BlackBoxDump* pending() const;
  void done();

  uint64_t dumps() const { return dumps_.load(std::memory_order_relaxed); }
  uint64_t skipped() const { return skipped_.load(std::memory_order_relaxed); }

 private:
  std::vector<BlackBoxRecord> ring_;
  std::size_t next_ = 0;
  std::size_t size_ = 0;
  BlackBoxDump dump_;
  std::atomic<bool> ready_{false};
  std::atomic<uint64_t> dumps_{0};
  std::atomic<uint64_t> skipped_{0};
};

// The dump as JSON lines: a header line ({"black_box":1, "mode", "cause", "health", "cycle",
// "time_ns", "period_ms", "records", "stages"}) then one object per cycle, oldest first.
std::string black_box_json_lines(const BlackBoxDump& dump, const std::vector<std::string>& stages);

// Writes the dump atomically to DIR/blackbox-<UTC time>-c<cycle>-<mode>.jsonl (DIR is created
// if missing), then removes the oldest blackbox-*.jsonl files beyond `keep`. Returns the
// file's path; throws std::runtime_error naming the directory or file and what failed.
std::string write_black_box(const BlackBoxDump& dump, const std::vector<std::string>& stages,
                            const std::string& dir, std::size_t keep);

}  // namespace scooter::app
