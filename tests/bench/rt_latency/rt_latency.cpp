// Benchmark: the executive's wake-up latency (actual wake minus release time) at 1 kHz
// under SCHED_FIFO where allowed, next to cyclictest (rt-tests) run in the same program
// with the same interval, loop count and priority. The ratio of the p99s says whether
// the executive adds jitter of its own beyond the kernel's (goal: at most 1.2).
#include <pthread.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "rt/clock.hpp"
#include "rt/executive.hpp"
#include "rt/histogram.hpp"
#include "rt/rt_setup.hpp"

namespace {

using scooter::rt::Deadline;

struct Figures {
  double min_us = 0, p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0, mean_us = 0;
};

void print_row(const char* name, const Figures& f) {
  std::printf("%-24s %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f\n", name, f.min_us, f.p50_us, f.p99_us,
              f.p999_us, f.max_us, f.mean_us);
}

// Nearest-rank percentile of sorted values.
double rank_of(const std::vector<int64_t>& sorted, double q) {
  const auto n = static_cast<double>(sorted.size());
  const auto rank = std::max<size_t>(1, static_cast<size_t>(std::ceil(q * n)));
  return static_cast<double>(sorted[std::min(rank, sorted.size()) - 1]);
}

Figures exact_figures(std::vector<int64_t> latencies_ns) {
  std::sort(latencies_ns.begin(), latencies_ns.end());
  Figures f;
  double sum = 0;
  for (int64_t v : latencies_ns) sum += static_cast<double>(v);
  f.min_us = static_cast<double>(latencies_ns.front()) / 1e3;
  f.p50_us = rank_of(latencies_ns, 0.50) / 1e3;
  f.p99_us = rank_of(latencies_ns, 0.99) / 1e3;
  f.p999_us = rank_of(latencies_ns, 0.999) / 1e3;
  f.max_us = static_cast<double>(latencies_ns.back()) / 1e3;
  f.mean_us = sum / static_cast<double>(latencies_ns.size()) / 1e3;
  return f;
}

Figures histogram_figures(const scooter::rt::LatencySummary& s) {
  return {static_cast<double>(s.min_ns) / 1e3, static_cast<double>(s.p50_ns) / 1e3,
          static_cast<double>(s.p99_ns) / 1e3, static_cast<double>(s.p999_ns) / 1e3,
          static_cast<double>(s.max_ns) / 1e3, s.mean_ns / 1e3};
}

// cyclictest -q -h prints one "<us> <count>" line per histogram bucket, then summary
// lines "# Min Latencies: 00003", "# Avg Latencies: ...", "# Max Latencies: ...",
// "# Histogram Overflows: ...". Percentiles come from the 1 us buckets.
std::optional<Figures> parse_cyclictest(const std::vector<std::string>& outputs, std::string& why) {
  std::map<long, uint64_t> buckets;
  std::optional<double> min_us, max_us;
  double avg_sum = 0;
  int avgs = 0;
  uint64_t overflows = 0;
  auto field = [](const std::string& l) { return std::stod(l.substr(l.find(':') + 1)); };
  for (const std::string& output : outputs) {
    std::istringstream lines(output);
    std::string line;
    while (std::getline(lines, line)) {
      if (line.rfind("# Min Latencies:", 0) == 0) {
        min_us = std::min(min_us.value_or(1e300), field(line));
      } else if (line.rfind("# Avg Latencies:", 0) == 0) {
        avg_sum += field(line);
        ++avgs;
      } else if (line.rfind("# Max Latencies:", 0) == 0) {
        max_us = std::max(max_us.value_or(0.0), field(line));
      } else if (line.rfind("# Histogram Overflows:", 0) == 0) {
        overflows += static_cast<uint64_t>(field(line));
      } else if (!line.empty() && line[0] != '#') {
        long us = 0;
        unsigned long long count = 0;
        if (std::sscanf(line.c_str(), "%ld %llu", &us, &count) == 2) buckets[us] += count;
      }
    }
  }
  const double avg_us = avgs > 0 ? avg_sum / avgs : 0.0;
  uint64_t total = overflows;
  for (const auto& [us, count] : buckets) total += count;
  if (!min_us || !max_us || avgs == 0 || total == 0) {
    why = "no histogram or summary in its output";
    return std::nullopt;
  }
  auto percentile = [&](double q) {
    const auto rank = static_cast<uint64_t>(std::ceil(q * static_cast<double>(total)));
    uint64_t below = 0;
    for (const auto& [us, count] : buckets) {
      below += count;
      if (below >= rank) return static_cast<double>(us);
    }
    return *max_us;  // in the overflow
  };
  return Figures{*min_us, percentile(0.50), percentile(0.99), percentile(0.999), *max_us, avg_us};
}

std::string run_command(const std::string& command, int& status) {
  std::string output;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) {
    status = -1;
    return output;
  }
  char buffer[4096];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) output.append(buffer, n);
  status = pclose(pipe);
  return output;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Wake-up latency of the scooterd executive, next to cyclictest"};
  int cycles = 10000;
  int period_us = 1000;
  int priority = 80;
  int cpu = -1;
  int rounds = 5;
  bool skip_cyclictest = false;
  app.add_option("-n,--cycles", cycles, "cycles to run (each tool)")
      ->check(CLI::Range(100, 10000000));
  app.add_option("-i,--period-us", period_us, "loop period")->check(CLI::Range(100, 1000000));
  app.add_option("-p,--priority", priority, "SCHED_FIFO priority (0: none)")
      ->check(CLI::Range(0, 99));
  app.add_option("-a,--cpu", cpu, "pin to this CPU (-1: no pinning)");
  app.add_option("-r,--rounds", rounds, "alternating rounds of each tool")
      ->check(CLI::Range(1, 100));
  app.add_flag("--no-cyclictest", skip_cyclictest, "do not run cyclictest");
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::warn);

  scooter::rt::RtOptions rt_options;
  rt_options.priority = priority;
  rt_options.lock_memory = true;
  rt_options.cpu = cpu;
  rt_options.prefault_stack_kb = 256;
  const scooter::rt::RtSetupResult setup = scooter::rt::apply_rt_setup(rt_options);
  if (!setup.ok()) {
    std::fprintf(stderr, "rt_latency: %s\n", setup.error.c_str());
    return 1;
  }

  // Rounds alternate between the executive and cyclictest so that the load of a shared
  // machine, which drifts over seconds, falls on both alike.
  const int round_cycles = std::max(100, cycles / rounds);
  std::vector<int64_t> latencies;
  latencies.reserve(static_cast<size_t>(round_cycles) * static_cast<size_t>(rounds));
  scooter::rt::Histogram histogram;  // the executive's own statistics, merged over rounds
  uint64_t deadline_misses = 0;
  uint64_t skipped_periods = 0;
  double jitter_sum_ns = 0;
  std::vector<std::string> cyclictest_outputs;
  std::string cyclictest_note;
  const std::string command = "cyclictest -m -p " + std::to_string(priority == 0 ? 1 : priority) +
                              " -i " + std::to_string(period_us) + " -l " +
                              std::to_string(round_cycles) + " -q -h 10000" +
                              (cpu >= 0 ? " -a " + std::to_string(cpu) : "");

  for (int round = 0; round < rounds; ++round) {
    if (priority > 0) {
      sched_param fifo{};
      fifo.sched_priority = priority;
      pthread_setschedparam(pthread_self(), SCHED_FIFO, &fifo);  // degraded above if refused
    }
    scooter::rt::MonotonicClock clock;
    scooter::rt::ExecutiveOptions options;
    options.period_ns = int64_t{period_us} * 1000;
    scooter::rt::Executive executive(clock, options);
    // A sense and an actuate stage with a little work each: the executive's own overhead
    // (timing, statistics, publishing) is what is measured around them.
    volatile uint64_t sink = 0;
    executive.add_stage({"sense", options.period_ns / 4}, [&](const Deadline&) {
      for (int i = 0; i < 200; ++i) sink = sink + static_cast<uint64_t>(i);
    });
    executive.add_stage({"actuate", options.period_ns / 4, true},
                        [&](const Deadline&) { sink = sink + 1; });
    for (int i = 0; i < 100; ++i) executive.run_once();  // warm-up
    executive.reset_stats();
    for (int i = 0; i < round_cycles; ++i) {
      const scooter::rt::CycleInfo& cycle = executive.run_once();
      latencies.push_back(cycle.wake_ns - cycle.release_ns);
      histogram.record(cycle.wake_ns - cycle.release_ns);
    }
    const scooter::rt::ExecutiveStats stats = executive.stats();
    deadline_misses += stats.deadline_misses;
    skipped_periods += stats.skipped_periods;
    jitter_sum_ns += stats.wake_latency.stddev_ns;

    // Back to the normal scheduler before starting a shell for cyclictest.
    sched_param normal{};
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
    if (!skip_cyclictest && cyclictest_note.empty()) {
      int status = 0;
      std::string output = run_command(command + " 2>&1", status);
      if (status != 0) {
        cyclictest_note = "cyclictest did not run (exit status " + std::to_string(status) +
                          "; is rt-tests installed?): " + output.substr(0, 200);
      } else {
        cyclictest_outputs.push_back(std::move(output));
      }
    }
  }
  std::optional<Figures> cyclictest;
  if (!skip_cyclictest && cyclictest_note.empty()) {
    cyclictest = parse_cyclictest(cyclictest_outputs, cyclictest_note);
  }

  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);

  std::printf("rt_latency: %d rounds of %d cycles at %d us, each tool\n", rounds, round_cycles,
              period_us);
  for (const auto& step : setup.applied) std::printf("  rt set-up: %s\n", step.c_str());
  for (const auto& step : setup.degraded) std::printf("  rt set-up LEFT OUT: %s\n", step.c_str());
  std::printf("\nwake-up latency, us         min      p50      p99    p99.9      max     mean\n");
  print_row("executive (exact)", exact_figures(latencies));
  print_row("executive (histogram)", histogram_figures(histogram.summary()));
  if (cyclictest) {
    print_row("cyclictest", *cyclictest);
  } else if (!skip_cyclictest) {
    std::printf("cyclictest: %s\n", cyclictest_note.c_str());
  }
  std::printf(
      "\njitter (stddev of latency, mean over rounds): %.1f us; deadline misses %llu, "
      "skipped periods %llu\n",
      jitter_sum_ns / rounds / 1e3, static_cast<unsigned long long>(deadline_misses),
      static_cast<unsigned long long>(skipped_periods));
  if (cyclictest && cyclictest->p99_us > 0) {
    const double ratio = exact_figures(latencies).p99_us / cyclictest->p99_us;
    std::printf("p99 ratio executive / cyclictest: %.2f (goal <= 1.2)  [%s]\n", ratio,
                command.c_str());
  }
  std::printf("peak RSS: %ld KiB\n", usage.ru_maxrss);
  return 0;
}
