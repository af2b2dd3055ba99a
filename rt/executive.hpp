// The fixed-rate executive: a periodic loop that sleeps to absolute release times and
// runs registered stages in order, each with a budget and a Deadline (DESIGN.md sec. 3).
// After an overrun the missed release times are dropped, not caught up in a burst;
// a cycle past its budget skips the non-critical stages but always runs the critical
// ones (actuate). After start it neither allocates nor locks.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rt/clock.hpp"
#include "rt/deadline.hpp"
#include "rt/executive_stats.hpp"
#include "rt/histogram.hpp"
#include "rt/triple_buffer.hpp"

namespace scooter::rt {

struct ExecutiveOptions {
  int64_t period_ns = 50'000'000;  // rt.period_ms
  // Past release + cycle_budget_ns, non-critical stages are skipped. 0: the period.
  int64_t cycle_budget_ns = 0;
  // How often the snapshot for other threads (read_published_stats) is refreshed,
  // on the loop's clock. 0: every cycle.
  int64_t stats_publish_interval_ns = 100'000'000;
  // Clock that times the stages for the statistics; nullptr: the loop's clock. A
  // lockstep simulation on a VirtualClock may pass a MonotonicClock here to report real
  // compute times; scheduling, skipping and Deadlines stay on the loop's clock.
  const Clock* stage_timer = nullptr;
};

struct StageOptions {
  std::string name;   // 1..kMaxStageNameLength characters, unique
  int64_t budget_ns;  // stages.<name>_ms; > 0
  bool critical = false;
};

// Called once per cycle. Must not throw, allocate or block (DESIGN.md section 3).
using StageFunction = std::function<void(const Deadline&)>;

// What the cycle just run did (for the loop's own thread).
struct CycleInfo {
  uint64_t index = 0;      // 0-based count of cycles run
  int64_t release_ns = 0;  // when it should have started
  int64_t wake_ns = 0;     // when it did
  int64_t end_ns = 0;      // when its last stage finished
  uint32_t stages_skipped = 0;
  uint64_t periods_skipped = 0;  // release times dropped because this cycle overran
  bool deadline_missed = false;  // it ended after the next release time
};

class Executive {
 public:
  // Throws std::invalid_argument for a period <= 0 or a cycle budget outside 0..period.
  Executive(Clock& clock, ExecutiveOptions options);
  ~Executive();
  Executive(const Executive&) = delete;
  Executive& operator=(const Executive&) = delete;

  // Before start only. Throws std::invalid_argument (naming the stage and what was
  // expected) for an empty, too long or duplicate name, a budget <= 0, too many stages,
  // or a registration after start. Returns the stage's index.
  size_t add_stage(StageOptions options, StageFunction function);

  // Fixes the first release time at the clock's now: the first cycle runs at once.
  // Called by the first run()/run_once() if not before.
  void start();
  bool started() const { return started_; }

  // Sleeps to the next release time and runs one cycle (lockstep simulation, tests).
  const CycleInfo& run_once();
  // Runs cycles until `stop` is set; the flag is checked after every sleep, so the loop
  // ends within one period of it being set. Returns the number of cycles run.
  uint64_t run(const std::atomic<bool>& stop);

  int64_t period_ns() const { return options_.period_ns; }
  int64_t next_release_ns() const { return next_release_ns_; }
  const CycleInfo& last_cycle() const { return last_; }
  uint32_t consecutive_deadline_misses() const { return consecutive_misses_; }
  size_t stage_count() const { return stages_.size(); }

  // The loop's thread (or any thread while the loop is not running): the figures now.
  ExecutiveStats stats() const;
  void stats(ExecutiveStats& out) const;
  // The loop's thread: refresh the snapshot for other threads now.
  void publish_stats();
  // ONE other thread: copies the newest published snapshot into out; false (out
  // untouched) when nothing was published since the last call.
  bool read_published_stats(ExecutiveStats& out);
  // The loop's thread: start the statistics afresh (e.g. after warm-up).
  void reset_stats();

 private:
  struct Stage {
    StageOptions options;
    StageFunction function;
    Histogram durations;
    uint64_t runs = 0;
    uint64_t skips = 0;
    uint64_t overruns = 0;
  };

  void run_cycle(int64_t release_ns);

  Clock& clock_;
  ExecutiveOptions options_;
  const Clock* stage_timer_;
  std::vector<Stage> stages_;
  bool started_ = false;
  int64_t next_release_ns_ = 0;
  int64_t next_publish_ns_ = 0;
  int64_t last_wake_ns_ = 0;
  CycleInfo last_;
  uint64_t cycles_ = 0;
  uint64_t deadline_misses_ = 0;
  uint64_t skipped_periods_ = 0;
  uint64_t late_cycles_ = 0;
  uint32_t consecutive_misses_ = 0;
  Histogram wake_latency_;
  Histogram period_;
  Histogram cycle_duration_;
  std::unique_ptr<TripleBuffer<ExecutiveStats>> published_;
};

}  // namespace scooter::rt
