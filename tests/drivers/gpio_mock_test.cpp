// The mock GPIO backend: inputs driven through the panel with the gpiod backend's debounce
// semantics, outputs read back, lines configured "none", and the shared-memory variant
// driven from another process (fork) and surviving a restart of the daemon side.
#include "drivers/mock/gpio_mock.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "drivers/gpio_backend.hpp"
#include "drivers/mock/shm_object.hpp"

namespace scooter::drivers {
namespace {

using mock::MockGpioLines;
using mock::MockGpioPanel;

constexpr int64_t kMs = 1'000'000;

GpioOptions all_lines() {
  GpioOptions options;
  options.lines = {"gpiochip0:4", "gpiochip0:5", "gpiochip0:6", "gpiochip0:7"};
  options.debounce_ns = 10 * kMs;
  return options;
}

std::vector<GpioEvent> poll(GpioLines& gpio, int64_t now_ns) {
  std::array<GpioEvent, 16> events{};
  const size_t n = gpio.poll_events(events, now_ns);
  return {events.begin(), events.begin() + static_cast<ptrdiff_t>(n)};
}

int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string unique_name(const char* what) {
  return std::string("test-") + what + "-" + std::to_string(::getpid());
}

TEST(GpioMock, InputIsReportedOnceStableForTheDebounceTime) {
  MockGpioLines gpio(all_lines(), 0);
  MockGpioPanel panel = gpio.panel();
  EXPECT_FALSE(gpio.active(GpioLine::kEstop));
  panel.set_input(GpioLine::kEstop, true, 100 * kMs);
  EXPECT_TRUE(poll(gpio, 105 * kMs).empty());
  EXPECT_FALSE(gpio.active(GpioLine::kEstop));
  const auto events = poll(gpio, 110 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].line, GpioLine::kEstop);
  EXPECT_TRUE(events[0].active);
  EXPECT_EQ(events[0].timestamp_ns, 100 * kMs);
  EXPECT_TRUE(gpio.active(GpioLine::kEstop));
  EXPECT_TRUE(poll(gpio, 200 * kMs).empty());
}

TEST(GpioMock, BounceAndGlitchBehaveAsOnTheRealDriver) {
  MockGpioLines gpio(all_lines(), 0);
  MockGpioPanel panel = gpio.panel();
  panel.set_input(GpioLine::kTeachButton, true, 100 * kMs);  // glitch of 5 ms
  panel.set_input(GpioLine::kTeachButton, false, 105 * kMs);
  for (int i = 0; i < 7; ++i) panel.set_input(GpioLine::kEstop, i % 2 == 0, (200 + i) * kMs);
  EXPECT_TRUE(poll(gpio, 215 * kMs).empty());  // last bounce at 206 ms
  const auto events = poll(gpio, 216 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].line, GpioLine::kEstop);
  EXPECT_EQ(events[0].timestamp_ns, 206 * kMs);
  EXPECT_FALSE(gpio.active(GpioLine::kTeachButton));
}

TEST(GpioMock, TapBetweenTwoPollsGivesPressAndRelease) {
  MockGpioLines gpio(all_lines(), 0);
  MockGpioPanel panel = gpio.panel();
  panel.set_input(GpioLine::kTeachButton, true, 100 * kMs);
  panel.set_input(GpioLine::kTeachButton, false, 140 * kMs);
  const auto events = poll(gpio, 150 * kMs);
  ASSERT_EQ(events.size(), 2U);
  EXPECT_TRUE(events[0].active);
  EXPECT_FALSE(events[1].active);
}

TEST(GpioMock, OverflowingEdgesAreRepairedFromTheLevel) {
  MockGpioLines gpio(all_lines(), 0);
  MockGpioPanel panel = gpio.panel();
  for (int i = 0; i < 41; ++i) panel.set_input(GpioLine::kEstop, i % 2 == 0, 100 * kMs + i);
  EXPECT_GT(panel.overflows(GpioLine::kEstop), 0U);
  poll(gpio, 101 * kMs);
  EXPECT_EQ(gpio.resyncs(), 1U);
  ASSERT_EQ(poll(gpio, 120 * kMs).size(), 1U);
  EXPECT_TRUE(gpio.active(GpioLine::kEstop));
}

TEST(GpioMock, OutputsAreReadBackAndCountPulses) {
  MockGpioLines gpio(all_lines(), 0);
  MockGpioPanel panel = gpio.panel();
  EXPECT_FALSE(panel.output(GpioLine::kStatusLed));
  gpio.set(GpioLine::kStatusLed, true);
  EXPECT_TRUE(panel.output(GpioLine::kStatusLed));
  for (int i = 0; i < 3; ++i) {  // three trigger pulses
    gpio.set(GpioLine::kCameraTrigger, true);
    gpio.set(GpioLine::kCameraTrigger, false);
  }
  EXPECT_EQ(panel.output_changes(GpioLine::kCameraTrigger), 6U);
  EXPECT_FALSE(panel.output(GpioLine::kCameraTrigger));
}

TEST(GpioMock, LinesConfiguredNoneDoNothing) {
  GpioOptions options;  // all "none"
  MockGpioLines gpio(options, 0);
  MockGpioPanel panel = gpio.panel();
  EXPECT_FALSE(gpio.has(GpioLine::kEstop));
  panel.set_input(GpioLine::kEstop, true, 0);
  EXPECT_TRUE(poll(gpio, 100 * kMs).empty());
  EXPECT_FALSE(gpio.active(GpioLine::kEstop));
  gpio.set(GpioLine::kStatusLed, true);
  EXPECT_FALSE(panel.output(GpioLine::kStatusLed));
}

TEST(GpioMock, DrivingAnOutputFromThePanelIsAnError) {
  MockGpioLines gpio(all_lines(), 0);
  try {
    gpio.panel().set_input(GpioLine::kStatusLed, true, 0);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("status_led is an output"), std::string::npos) << e.what();
  }
}

TEST(GpioMock, SharedBlockIsDrivenFromAnotherProcess) {
  const std::string name = unique_name("gpio-proc");
  MockGpioLines::remove_shared(name);
  GpioOptions options = all_lines();
  options.backend = "mock:" + name;
  auto gpio = open_gpio_lines(options);
  gpio->set(GpioLine::kStatusLed, true);

  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The HIL test's side: press the e-stop once the daemon's LED is on, then let go of it.
    int status = 1;
    try {
      MockGpioPanel panel = MockGpioPanel::attach(name);
      if (panel.output(GpioLine::kStatusLed)) {
        panel.set_input(GpioLine::kEstop, true);
        status = 0;
      }
    } catch (...) {
    }
    ::_exit(status);
  }
  int status = -1;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);

  const auto events = poll(*gpio, monotonic_ns() + 20 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].line, GpioLine::kEstop);
  EXPECT_TRUE(events[0].active);
  EXPECT_TRUE(gpio->active(GpioLine::kEstop));
  MockGpioLines::remove_shared(name);
}

TEST(GpioMock, SharedBlockSurvivesARestartOfTheDaemonSide) {
  const std::string name = unique_name("gpio-restart");
  MockGpioLines::remove_shared(name);
  MockGpioPanel panel = MockGpioPanel::attach(name);
  panel.set_input(GpioLine::kEstop, true, 0);
  {
    MockGpioLines first(all_lines(), name, 10 * kMs);
    EXPECT_TRUE(first.active(GpioLine::kEstop));  // starts at the current level
    first.set(GpioLine::kStatusLed, true);
    EXPECT_TRUE(panel.output(GpioLine::kStatusLed));
  }
  EXPECT_FALSE(panel.output(GpioLine::kStatusLed));  // left safe on exit
  MockGpioLines second(all_lines(), name, 20 * kMs);
  EXPECT_TRUE(second.active(GpioLine::kEstop));
  EXPECT_TRUE(poll(second, 30 * kMs).empty());  // old edges are history, not events
  panel.set_input(GpioLine::kEstop, false, 40 * kMs);
  const auto events = poll(second, 60 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_FALSE(events[0].active);
  MockGpioLines::remove_shared(name);
}

TEST(GpioMock, SharedBlockWithABadHeaderIsRefused) {
  const std::string name = unique_name("gpio-bad");
  MockGpioLines::remove_shared(name);
  {
    auto mapping = mock::ShmMapping::open_or_create(mock::shm_object_name("gpio", name),
                                                    sizeof(mock::MockGpioBlock), 0600);
    std::memset(mapping.data(), 0x5a, 8);
  }
  try {
    MockGpioLines gpio(all_lines(), name, 0);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/scooter-gpio-" + name + ": bad header"),
              std::string::npos)
        << e.what();
  }
  MockGpioLines::remove_shared(name);
}

TEST(GpioMock, SharedBlockOfAnotherSizeIsRefused) {
  const std::string name = unique_name("gpio-size");
  MockGpioLines::remove_shared(name);
  { mock::ShmMapping::open_or_create(mock::shm_object_name("gpio", name), 100, 0600); }
  try {
    MockGpioPanel::attach(name);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("has 100 bytes, expected"), std::string::npos) << e.what();
  }
  MockGpioLines::remove_shared(name);
}

}  // namespace
}  // namespace scooter::drivers
