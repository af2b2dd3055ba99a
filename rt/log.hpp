// Logging: spdlog to stderr, or to the journal when running under systemd
// (JOURNAL_STREAM set), and a rate limiter for conditions that repeat every cycle.
#pragma once

#include <spdlog/spdlog.h>

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace scooter::rt {

enum class LogTarget { kAuto, kStderr, kJournal };

// Parses "trace|debug|info|warn|error|critical|off"; nullopt for anything else.
std::optional<spdlog::level::level_enum> parse_log_level(std::string_view name);

// Installs the default logger. kAuto picks the journal when JOURNAL_STREAM names our
// stderr (systemd's documented test), stderr otherwise.
void setup_logging(spdlog::level::level_enum level, LogTarget target = LogTarget::kAuto);

// True when JOURNAL_STREAM matches the device and inode of stderr.
bool stderr_is_journal();

// Lets a repeating condition through at most once per interval and counts the rest:
//   if (auto n = limiter.allow(now_ns)) spdlog::warn("camera stale ({} more suppressed)", *n - 1);
// allow() returns the number of occurrences since the last one let through (including
// this one), or nullopt when suppressed. Lock-free and allocation-free: safe in the loop.
class RateLimiter {
 public:
  explicit RateLimiter(int64_t interval_ns = 1'000'000'000) : interval_ns_(interval_ns) {}

  std::optional<uint64_t> allow(int64_t now_ns);
  uint64_t total() const { return total_.load(std::memory_order_relaxed); }

 private:
  int64_t interval_ns_;
  std::atomic<int64_t> next_ns_{INT64_MIN};
  std::atomic<uint64_t> pending_{0};
  std::atomic<uint64_t> total_{0};
};

}  // namespace scooter::rt
