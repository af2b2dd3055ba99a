// RT set-up: each step that is not permitted logs exactly one warning and the rest go
// on; with require set the first failure is an error naming the step and errno text.
#include "rt/rt_setup.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <fstream>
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
int fail_lock(bool) {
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
  EXPECT_TRUE(contains(warnings[0],
                       "mlockall(MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT): Operation not permitted"))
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
  EXPECT_TRUE(contains(result.error,
                       "mlockall(MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT): Operation not permitted"))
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

// VmRSS of this process, kB (VmLck counts the locked mappings' whole size, touched or not).
long resident_kb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

// In a child process (the lock is the whole process's): locks memory as the options say, maps
// 64 MiB, touches 16 MiB of it; exits 0 if the resident size grew as the flag says, 77 when
// mlockall is not permitted here, 1..3 for the step that failed.
int lock_child(bool on_fault) {
  const pid_t pid = fork();
  if (pid == 0) {
    RtOptions options;
    options.lock_memory = true;
    options.lock_on_fault = on_fault;
    if (!apply_rt_setup(options).degraded.empty()) _exit(77);
    constexpr std::size_t kMapped = std::size_t{64} << 20, kTouched = std::size_t{16} << 20;
    const long before = resident_kb();
    auto* area = static_cast<char*>(
        mmap(nullptr, kMapped, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0));
    if (area == MAP_FAILED) _exit(1);
    const long mapped = resident_kb() - before;
    for (std::size_t i = 0; i < kTouched; i += 4096) area[i] = 1;
    const long touched = resident_kb() - before;
    if (on_fault) {
      // Nothing made resident by the mapping; the touched pages are (and locked).
      if (mapped > 1024) _exit(2);
      if (touched < 15 * 1024 || touched > 20 * 1024) _exit(3);
    } else if (mapped < 63 * 1024) {
      _exit(2);  // without MCL_ONFAULT the whole mapping is made resident
    }
    _exit(0);
  }
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

TEST(RtSetupOnThisMachine, LockOnFaultLocksTouchedPagesOnly) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "the sanitizer's shadow memory makes the resident size meaningless here";
#endif
  const int on_fault = lock_child(true);
  if (on_fault == 77) GTEST_SKIP() << "mlockall is not permitted here (no CAP_IPC_LOCK)";
  EXPECT_EQ(on_fault, 0) << "1: mmap failed, 2: the mapping was locked before it was touched, "
                            "3: the 16 MiB touched are not what became resident";
  EXPECT_EQ(lock_child(false), 0)
      << "without MCL_ONFAULT the whole 64 MiB mapping should be made resident";
}

}  // namespace
}  // namespace scooter::rt
