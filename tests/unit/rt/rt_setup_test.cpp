// RT set-up: each step that is not permitted logs exactly one warning and the rest go
// on; with require set the first failure is an error naming the step and errno text.
#include "rt/rt_setup.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <cerrno>
#include <memory>
#include <string>
#include <vector>

namespace scooter::rt {
namespace {

// Captures what the set-up logs.
class LogCapture {
 public:
  LogCapture() : sink_(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(64)) {
    previous_ = spdlog::default_logger();
    auto logger = std::make_shared<spdlog::logger>("capture", sink_);
    logger->set_pattern("%l %v");
    logger->set_level(spdlog::level::trace);
    spdlog::set_default_logger(logger);
  }
  ~LogCapture() { spdlog::set_default_logger(previous_); }
  std::vector<std::string> warnings() const {
    std::vector<std::string> out;
    for (const auto& line : sink_->last_formatted()) {
      if (line.rfind("warning ", 0) == 0) out.push_back(line);
    }
    return out;
  }

 private:
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink_;
  std::shared_ptr<spdlog::logger> previous_;
};

int g_calls = 0;
int fail_priority(int) {
  return ++g_calls, EPERM;
}
int fail_lock() {
  return ++g_calls, EPERM;
}
int fail_pin(int) {
  return ++g_calls, EPERM;
}
int fail_prefault(int) {
  return ++g_calls, ENOMEM;
}
const RtSystemCalls kNotPermitted{fail_priority, fail_lock, fail_pin, fail_prefault};

RtOptions all_steps() {
  RtOptions options;
  options.priority = 80;
  options.lock_memory = true;
  options.cpu = 1;
  options.prefault_stack_kb = 64;
  return options;
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(RtSetup, StepsNotPermittedDegradeWithOneWarningEach) {
  LogCapture capture;
  g_calls = 0;
  const RtSetupResult result = apply_rt_setup(all_steps(), kNotPermitted);
  EXPECT_TRUE(result.ok()) << result.error;
  EXPECT_EQ(g_calls, 4);
  EXPECT_TRUE(result.applied.empty());
  ASSERT_EQ(result.degraded.size(), 4u);
  const auto warnings = capture.warnings();
  ASSERT_EQ(warnings.size(), 4u);
  EXPECT_TRUE(contains(warnings[0], "mlockall(MCL_CURRENT|MCL_FUTURE): Operation not permitted"))
      << warnings[0];
  EXPECT_TRUE(contains(warnings[1], "stack prefault 64 KiB")) << warnings[1];
  EXPECT_TRUE(contains(warnings[1], "ENOMEM")) << warnings[1];
  EXPECT_TRUE(contains(warnings[2], "CPU affinity to CPU 1: Operation not permitted (EPERM)"))
      << warnings[2];
  EXPECT_TRUE(contains(warnings[3], "SCHED_FIFO priority 80: Operation not permitted (EPERM)"))
      << warnings[3];
  for (const auto& w : warnings) EXPECT_TRUE(contains(w, "rt.require")) << w;
}

TEST(RtSetup, RequireMakesTheFirstFailureAnErrorNamingTheStep) {
  LogCapture capture;
  g_calls = 0;
  RtOptions options = all_steps();
  options.require = true;
  const RtSetupResult result = apply_rt_setup(options, kNotPermitted);
  ASSERT_FALSE(result.ok());
  EXPECT_TRUE(contains(result.error, "rt.require")) << result.error;
  EXPECT_TRUE(contains(result.error, "mlockall(MCL_CURRENT|MCL_FUTURE): Operation not permitted"))
      << result.error;
  EXPECT_EQ(g_calls, 1);  // nothing after the failed step was tried
  EXPECT_TRUE(capture.warnings().empty());
}

TEST(RtSetup, ValuesOutOfRangeAreErrorsWhateverRequireSays) {
  RtOptions options;
  options.priority = 150;
  RtSetupResult result = apply_rt_setup(options, kNotPermitted);
  EXPECT_TRUE(contains(result.error, "rt.priority must be 0..99")) << result.error;
  EXPECT_TRUE(contains(result.error, "got 150")) << result.error;
  options = RtOptions{};
  options.cpu = -3;
  result = apply_rt_setup(options, kNotPermitted);
  EXPECT_TRUE(contains(result.error, "rt.cpu")) << result.error;
  options = RtOptions{};
  options.prefault_stack_kb = -1;
  result = apply_rt_setup(options, kNotPermitted);
  EXPECT_TRUE(contains(result.error, "rt.prefault_stack_kb")) << result.error;
}

TEST(RtSetup, NothingAskedNothingDone) {
  g_calls = 0;
  const RtSetupResult result = apply_rt_setup(RtOptions{}, kNotPermitted);
  EXPECT_TRUE(result.ok());
  EXPECT_EQ(g_calls, 0);
  EXPECT_TRUE(result.applied.empty());
  EXPECT_TRUE(result.degraded.empty());
}

TEST(RtSetupOnThisMachine, ImpossibleCpuDegradesWithAWarning) {
  LogCapture capture;
  RtOptions options;
  options.cpu = 4000;  // no such CPU
  const RtSetupResult result = apply_rt_setup(options);
  EXPECT_TRUE(result.ok()) << result.error;
  ASSERT_EQ(result.degraded.size(), 1u);
  EXPECT_TRUE(contains(result.degraded[0], "CPU affinity to CPU 4000: Invalid argument (EINVAL)"))
      << result.degraded[0];
  EXPECT_EQ(capture.warnings().size(), 1u);
}

TEST(RtSetupOnThisMachine, StackPrefaultWithinTheLimitIsApplied) {
  LogCapture capture;
  RtOptions options;
  options.prefault_stack_kb = 128;
  const RtSetupResult result = apply_rt_setup(options);
  EXPECT_TRUE(result.ok()) << result.error;
  ASSERT_EQ(result.applied.size(), 1u);
  EXPECT_TRUE(contains(result.applied[0], "stack prefault 128 KiB")) << result.applied[0];
}

TEST(RtSetupOnThisMachine, StackPrefaultBeyondTheLimitIsRefused) {
  RtOptions options;
  options.prefault_stack_kb = 64 * 1024 * 1024;  // 64 GiB
  options.require = true;
  const RtSetupResult result = apply_rt_setup(options);
  ASSERT_FALSE(result.ok());
  EXPECT_TRUE(contains(result.error, "stack prefault 67108864 KiB")) << result.error;
}

}  // namespace
}  // namespace scooter::rt
