// The fixed-rate executive (see executive.hpp).
#include "rt/executive.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

namespace scooter::rt {

Executive::Executive(Clock& clock, ExecutiveOptions options)
    : clock_(clock),
      options_(options),
      stage_timer_(options.stage_timer != nullptr ? options.stage_timer : &clock),
      published_(std::make_unique<TripleBuffer<ExecutiveStats>>()) {
  if (options_.period_ns <= 0) {
    throw std::invalid_argument("Executive: period_ns must be > 0, got " +
                                std::to_string(options_.period_ns));
  }
  if (options_.cycle_budget_ns < 0 || options_.cycle_budget_ns > options_.period_ns) {
    throw std::invalid_argument("Executive: cycle_budget_ns must be 0..period_ns (" +
                                std::to_string(options_.period_ns) + "), got " +
                                std::to_string(options_.cycle_budget_ns));
  }
  if (options_.cycle_budget_ns == 0) options_.cycle_budget_ns = options_.period_ns;
  if (options_.stats_publish_interval_ns < 0) {
    throw std::invalid_argument("Executive: stats_publish_interval_ns must be >= 0, got " +
                                std::to_string(options_.stats_publish_interval_ns));
  }
  stages_.reserve(kMaxStages);
}

Executive::~Executive() = default;

size_t Executive::add_stage(StageOptions options, StageFunction function) {
  const std::string what = "Executive::add_stage: stage '" + options.name + "': ";
  if (started_) throw std::invalid_argument(what + "stages must be added before start");
  if (options.name.empty() || options.name.size() > kMaxStageNameLength) {
    throw std::invalid_argument(what + "name must be 1.." + std::to_string(kMaxStageNameLength) +
                                " characters");
  }
  for (const auto& stage : stages_) {
    if (stage.options.name == options.name) throw std::invalid_argument(what + "name in use");
  }
  if (options.budget_ns <= 0) {
    throw std::invalid_argument(what + "budget_ns must be > 0, got " +
                                std::to_string(options.budget_ns));
  }
  if (!function) throw std::invalid_argument(what + "no function given");
  if (stages_.size() >= kMaxStages) {
    throw std::invalid_argument(what + "at most " + std::to_string(kMaxStages) +
                                " stages are supported");
  }
  stages_.push_back(Stage{std::move(options), std::move(function), {}, 0, 0, 0});
  return stages_.size() - 1;
}

void Executive::start() {
  if (started_) return;
  started_ = true;
  next_release_ns_ = clock_.now_ns();
  next_publish_ns_ = next_release_ns_;
  publish_stats();
}

const CycleInfo& Executive::run_once() {
  start();
  const int64_t release = next_release_ns_;
  clock_.sleep_until_ns(release);
  run_cycle(release);
  return last_;
}

uint64_t Executive::run(const std::atomic<bool>& stop) {
  start();
  const uint64_t first = cycles_;
  while (!stop.load(std::memory_order_acquire)) {
    const int64_t release = next_release_ns_;
    clock_.sleep_until_ns(release);
    if (stop.load(std::memory_order_acquire)) break;
    run_cycle(release);
  }
  publish_stats();
  return cycles_ - first;
}

void Executive::run_cycle(int64_t release_ns) {
  const int64_t wake = clock_.now_ns();
  wake_latency_.record(wake - release_ns);
  if (cycles_ > 0) period_.record(wake - last_wake_ns_);
  last_wake_ns_ = wake;

  const int64_t cycle_deadline = release_ns + options_.cycle_budget_ns;
  uint32_t skipped = 0;
  for (auto& stage : stages_) {
    const int64_t start = clock_.now_ns();
    if (!stage.options.critical && start >= cycle_deadline) {
      ++stage.skips;
      ++skipped;
      continue;
    }
    // A non-critical stage may not take the cycle past its budget; a critical one gets
    // its own budget however late it starts.
    int64_t stage_deadline = start + stage.options.budget_ns;
    if (!stage.options.critical) stage_deadline = std::min(stage_deadline, cycle_deadline);
    const int64_t t0 = stage_timer_->now_ns();
    stage.function(Deadline(clock_, stage_deadline));
    const int64_t took = stage_timer_->now_ns() - t0;
    stage.durations.record(took);
    ++stage.runs;
    if (took > stage.options.budget_ns) ++stage.overruns;
  }
  const int64_t end = clock_.now_ns();
  cycle_duration_.record(end - wake);
  if (skipped > 0 || end > cycle_deadline) ++late_cycles_;

  // Release times r_k = release + k * period (k >= 1) that are already past are dropped:
  // the next cycle runs at the first one still ahead, with no burst of catch-up cycles.
  const int64_t period = options_.period_ns;
  uint64_t dropped = 0;
  if (end > release_ns + period) dropped = static_cast<uint64_t>((end - release_ns - 1) / period);
  next_release_ns_ = release_ns + static_cast<int64_t>(dropped + 1) * period;
  if (dropped > 0) {
    ++deadline_misses_;
    ++consecutive_misses_;
    skipped_periods_ += dropped;
  } else {
    consecutive_misses_ = 0;
  }

  last_.index = cycles_;
  last_.release_ns = release_ns;
  last_.wake_ns = wake;
  last_.end_ns = end;
  last_.stages_skipped = skipped;
  last_.periods_skipped = dropped;
  last_.deadline_missed = dropped > 0;
  ++cycles_;

  if (end >= next_publish_ns_) {
    publish_stats();
    next_publish_ns_ = end + options_.stats_publish_interval_ns;
  }
}

void Executive::stats(ExecutiveStats& out) const {
  out.period_ns = options_.period_ns;
  out.cycle_budget_ns = options_.cycle_budget_ns;
  out.cycles = cycles_;
  out.deadline_misses = deadline_misses_;
  out.skipped_periods = skipped_periods_;
  out.consecutive_deadline_misses = consecutive_misses_;
  out.late_cycles = late_cycles_;
  out.wake_latency = wake_latency_.summary();
  out.period = period_.summary();
  out.cycle_duration = cycle_duration_.summary();
  out.stage_count = stages_.size();
  for (size_t i = 0; i < stages_.size(); ++i) {
    const Stage& stage = stages_[i];
    StageStats& s = out.stages[i];
    s.name_chars.fill('\0');
    std::copy_n(stage.options.name.begin(),
                std::min(stage.options.name.size(), kMaxStageNameLength), s.name_chars.begin());
    s.budget_ns = stage.options.budget_ns;
    s.critical = stage.options.critical;
    s.runs = stage.runs;
    s.skips = stage.skips;
    s.overruns = stage.overruns;
    s.duration = stage.durations.summary();
  }
  for (size_t i = stages_.size(); i < kMaxStages; ++i) out.stages[i] = StageStats{};
}

ExecutiveStats Executive::stats() const {
  ExecutiveStats out;
  stats(out);
  return out;
}

void Executive::publish_stats() {
  stats(published_->write_buffer());
  published_->publish();
}

bool Executive::read_published_stats(ExecutiveStats& out) {
  return published_->try_read(out);
}

void Executive::reset_stats() {
  cycles_ = 0;
  deadline_misses_ = 0;
  skipped_periods_ = 0;
  late_cycles_ = 0;
  consecutive_misses_ = 0;
  wake_latency_.reset();
  period_.reset();
  cycle_duration_.reset();
  for (auto& stage : stages_) {
    stage.durations.reset();
    stage.runs = stage.skips = stage.overruns = 0;
  }
}

}  // namespace scooter::rt
