// Logging set-up and the rate limiter (see log.hpp).
#include "rt/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <memory>

namespace scooter::rt {

std::optional<spdlog::level::level_enum> parse_log_level(std::string_view name) {
  static constexpr std::pair<std::string_view, spdlog::level::level_enum> kLevels[] = {
      {"trace", spdlog::level::trace}, {"debug", spdlog::level::debug},
      {"info", spdlog::level::info},   {"warn", spdlog::level::warn},
      {"error", spdlog::level::err},   {"critical", spdlog::level::critical},
      {"off", spdlog::level::off}};
  for (const auto& [key, level] : kLevels) {
    if (key == name) return level;
  }
  return std::nullopt;
}

bool stderr_is_journal() {
  // systemd.exec(5): JOURNAL_STREAM is "DEVICE:INODE" of the stream connected to stderr.
  const char* value = std::getenv("JOURNAL_STREAM");  // NOLINT(concurrency-mt-unsafe): start-up
  if (value == nullptr) return false;
  unsigned long long dev = 0;
  unsigned long long ino = 0;
  if (std::sscanf(value, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st {};
  if (fstat(STDERR_FILENO, &st) != 0) return false;
  return st.st_dev == dev && st.st_ino == ino;
}

void setup_logging(spdlog::level::level_enum level, LogTarget target) {
  if (target == LogTarget::kAuto) {
    target = stderr_is_journal() ? LogTarget::kJournal : LogTarget::kStderr;
  }
  std::shared_ptr<spdlog::logger> logger;
  if (target == LogTarget::kJournal) {
    // The journal adds its own time stamp and priority.
    logger = std::make_shared<spdlog::logger>(
        "scooterd", std::make_shared<spdlog::sinks::systemd_sink_mt>("scooterd"));
    logger->set_pattern("%v");
  } else {
    logger = std::make_shared<spdlog::logger>(
        "scooterd", std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
    logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%-5l%$ %v");
  }
  logger->set_level(level);
  logger->flush_on(spdlog::level::warn);
  spdlog::set_default_logger(std::move(logger));
}

std::optional<uint64_t> RateLimiter::allow(int64_t now_ns) {
  total_.fetch_add(1, std::memory_order_relaxed);
  const uint64_t count = pending_.fetch_add(1, std::memory_order_relaxed) + 1;
  int64_t next = next_ns_.load(std::memory_order_relaxed);
  if (now_ns < next) return std::nullopt;
  if (!next_ns_.compare_exchange_strong(next, now_ns + interval_ns_, std::memory_order_relaxed)) {
    return std::nullopt;  // another thread let this interval's occurrence through
  }
  pending_.fetch_sub(count, std::memory_order_relaxed);
  return count;
}

}  // namespace scooter::rt
