// The gpiod backend against the fake chips: how lines are requested, debounce of edge
// events, e-stop polarity, safe outputs, and each fault (missing chip, busy line, offset
// out of range, bouncing and chattering inputs, failing reads and writes).
#include <gtest/gtest.h>

#include <array>
#include <memory>
#include <stdexcept>
#include <string>

#include "drivers/gpio_backend.hpp"
#include "drivers/gpiod/gpiod_lines.hpp"
#include "gpio_fake_chip.hpp"

namespace scooter::drivers {
namespace {

using gpiod::GpiodLines;
using testing::FakeGpioChips;

constexpr int64_t kMs = 1'000'000;

class GpiodLinesTest : public ::testing::Test {
 protected:
  GpiodLinesTest() : chips_(std::make_shared<FakeGpioChips>()) {
    chips_->add_chip("gpiochip0", "pinctrl-bcm2711", 58);
    chips_->add_chip("gpiochip1", "raspberrypi-exp-gpio", 8);
    chips_->line("gpiochip0", 4).value = 1;  // e-stop released: pulled up
    options_.backend = "gpiod";
    options_.lines = {"gpiochip0:4", "gpiochip0:5", "gpiochip0:6", "gpiochip1:2"};
    options_.debounce_ns = 10 * kMs;
  }
  ~GpiodLinesTest() override { EXPECT_EQ(chips_->blocking_reads(), 0U) << "a read would block"; }

  std::unique_ptr<GpiodLines> open() { return std::make_unique<GpiodLines>(options_, chips_, 0); }
  std::string open_error() {
    try {
      open();
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "(no error)";
  }
  static std::vector<GpioEvent> poll(GpiodLines& gpio, int64_t now_ns) {
    std::array<GpioEvent, 16> events{};
    const size_t n = gpio.poll_events(events, now_ns);
    return {events.begin(), events.begin() + static_cast<ptrdiff_t>(n)};
  }

  std::shared_ptr<FakeGpioChips> chips_;
  GpioOptions options_;
};

TEST_F(GpiodLinesTest, RequestsEachLineAsScooterdWithEdgeEventsOrSafeOutputs) {
  auto gpio = open();
  const auto& estop = chips_->line("gpiochip0", 4);
  EXPECT_EQ(estop.consumer, "scooterd");
  EXPECT_EQ(estop.request_type, GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES);
  EXPECT_TRUE(estop.nonblocking);
  EXPECT_EQ(chips_->line("gpiochip0", 5).request_type, GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES);
  const auto& led = chips_->line("gpiochip0", 6);
  EXPECT_EQ(led.consumer, "scooterd");
  EXPECT_EQ(led.request_type, GPIOD_LINE_REQUEST_DIRECTION_OUTPUT);
  EXPECT_EQ(led.value, 0);  // LED off
  EXPECT_EQ(chips_->line("gpiochip1", 2).request_type, GPIOD_LINE_REQUEST_DIRECTION_OUTPUT);
  EXPECT_EQ(chips_->line("gpiochip1", 2).value, 0);  // trigger low
  EXPECT_EQ(chips_->lines_held_by("scooterd"), 4);
  EXPECT_EQ(chips_->open_handles(), 2);  // each chip opened once
  for (int i = 0; i < kGpioLineCount; ++i) EXPECT_TRUE(gpio->has(static_cast<GpioLine>(i)));
  EXPECT_FALSE(gpio->active(GpioLine::kEstop));  // high = released (active low)
  EXPECT_FALSE(gpio->active(GpioLine::kTeachButton));
}

TEST_F(GpiodLinesTest, ReleasesEverythingWhenClosed) {
  open().reset();
  EXPECT_EQ(chips_->lines_held_by("scooterd"), 0);
  EXPECT_EQ(chips_->open_handles(), 0);
}

TEST_F(GpiodLinesTest, LinesConfiguredNoneAreNotRequested) {
  options_.lines = {"gpiochip0:4", "none", "none", "none"};
  auto gpio = open();
  EXPECT_TRUE(gpio->has(GpioLine::kEstop));
  EXPECT_FALSE(gpio->has(GpioLine::kTeachButton));
  EXPECT_FALSE(gpio->has(GpioLine::kStatusLed));
  EXPECT_FALSE(gpio->active(GpioLine::kTeachButton));
  gpio->set(GpioLine::kStatusLed, true);  // ignored
  EXPECT_EQ(chips_->lines_held_by("scooterd"), 1);
  EXPECT_EQ(chips_->open_handles(), 1);
}

TEST_F(GpiodLinesTest, FindsChipsByPathLabelAndNumber) {
  options_.lines = {"/dev/gpiochip0:4", "pinctrl-bcm2711:5", "1:3", "none"};
  auto gpio = open();
  EXPECT_EQ(chips_->line("gpiochip0", 4).consumer, "scooterd");
  EXPECT_EQ(chips_->line("gpiochip0", 5).consumer, "scooterd");
  EXPECT_EQ(chips_->line("gpiochip1", 3).consumer, "scooterd");
}

TEST_F(GpiodLinesTest, MissingChipIsAnErrorNamingLineChipAndOffset) {
  options_.lines[1] = "gpiochip7:17";
  const std::string error = open_error();
  EXPECT_NE(error.find("teach_button"), std::string::npos) << error;
  EXPECT_NE(error.find("gpiochip7:17"), std::string::npos) << error;
  EXPECT_NE(error.find("cannot open GPIO chip 'gpiochip7'"), std::string::npos) << error;
  EXPECT_NE(error.find("No such file"), std::string::npos) << error;
  // What was requested before the failure is given back.
  EXPECT_EQ(chips_->lines_held_by("scooterd"), 0);
  EXPECT_EQ(chips_->open_handles(), 0);
}

TEST_F(GpiodLinesTest, BusyLineIsAnErrorNamingChipOffsetAndHolder) {
  chips_->occupy("gpiochip0", 6, "gpio-leds");
  const std::string error = open_error();
  EXPECT_NE(error.find("status_led"), std::string::npos) << error;
  EXPECT_NE(error.find("gpiochip0:6 is busy"), std::string::npos) << error;
  EXPECT_NE(error.find("'gpio-leds'"), std::string::npos) << error;
  EXPECT_EQ(chips_->lines_held_by("scooterd"), 0);
  EXPECT_EQ(chips_->line("gpiochip0", 6).consumer, "gpio-leds");  // not ours to release
  EXPECT_EQ(chips_->open_handles(), 0);
}

TEST_F(GpiodLinesTest, OffsetOutOfRangeIsAnErrorNamingTheChipsSize) {
  options_.lines[3] = "gpiochip1:8";
  const std::string error = open_error();
  EXPECT_NE(error.find("camera_trigger"), std::string::npos) << error;
  EXPECT_NE(error.find("offset 8 is out of range for chip gpiochip1 (8 lines, offsets 0-7)"),
            std::string::npos)
      << error;
}

TEST_F(GpiodLinesTest, OneLineForTwoFunctionsIsAnError) {
  options_.lines[1] = "/dev/gpiochip0:4";  // the e-stop's line under another name
  const std::string error = open_error();
  EXPECT_NE(error.find("estop and teach_button are both configured as gpiochip0:4"),
            std::string::npos)
      << error;
}

TEST_F(GpiodLinesTest, EstopIsActiveLowAndReportedOnceStableForTheDebounceTime) {
  auto gpio = open();
  chips_->drive("gpiochip0", 4, 0, 100 * kMs);  // pressed: pulled to ground
  EXPECT_TRUE(poll(*gpio, 105 * kMs).empty());
  EXPECT_FALSE(gpio->active(GpioLine::kEstop));
  const auto events = poll(*gpio, 111 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].line, GpioLine::kEstop);
  EXPECT_TRUE(events[0].active);
  EXPECT_EQ(events[0].timestamp_ns, 100 * kMs);  // when the level began
  EXPECT_TRUE(gpio->active(GpioLine::kEstop));
  EXPECT_TRUE(poll(*gpio, 200 * kMs).empty());  // reported once

  chips_->drive("gpiochip0", 4, 1, 300 * kMs);  // released
  const auto released = poll(*gpio, 320 * kMs);
  ASSERT_EQ(released.size(), 1U);
  EXPECT_FALSE(released[0].active);
  EXPECT_FALSE(gpio->active(GpioLine::kEstop));
}

TEST_F(GpiodLinesTest, BouncingContactGivesOneEventAfterItSettles) {
  auto gpio = open();
  int level = 1;
  for (int i = 0; i < 9; ++i) {  // 9 edges 1 ms apart, ending low (pressed)
    level ^= 1;
    chips_->drive("gpiochip0", 4, level, (100 + i) * kMs);
  }
  ASSERT_EQ(level, 0);
  EXPECT_TRUE(poll(*gpio, 108 * kMs + 500'000).empty());
  EXPECT_TRUE(poll(*gpio, 117 * kMs).empty());  // last edge at 108 ms
  const auto events = poll(*gpio, 118 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_TRUE(events[0].active);
  EXPECT_EQ(events[0].timestamp_ns, 108 * kMs);
  EXPECT_EQ(gpio->stats().edges, 9U);
  EXPECT_EQ(gpio->stats().resyncs, 0U);
}

TEST_F(GpiodLinesTest, GlitchShorterThanTheDebounceTimeIsIgnored) {
  auto gpio = open();
  chips_->drive("gpiochip0", 4, 0, 100 * kMs);
  chips_->drive("gpiochip0", 4, 1, 106 * kMs);
  EXPECT_TRUE(poll(*gpio, 500 * kMs).empty());
  EXPECT_FALSE(gpio->active(GpioLine::kEstop));
}

TEST_F(GpiodLinesTest, PressAndReleaseBetweenTwoPollsGiveTwoEvents) {
  auto gpio = open();
  chips_->drive("gpiochip0", 5, 1, 100 * kMs);  // teach button, active high
  chips_->drive("gpiochip0", 5, 0, 130 * kMs);
  const auto events = poll(*gpio, 150 * kMs);
  ASSERT_EQ(events.size(), 2U);
  EXPECT_EQ(events[0].line, GpioLine::kTeachButton);
  EXPECT_TRUE(events[0].active);
  EXPECT_EQ(events[0].timestamp_ns, 100 * kMs);
  EXPECT_FALSE(events[1].active);
  EXPECT_EQ(events[1].timestamp_ns, 130 * kMs);
  EXPECT_FALSE(gpio->active(GpioLine::kTeachButton));
}

TEST_F(GpiodLinesTest, LostEdgesFromAFullKernelQueueAreRepairedFromTheLevel) {
  auto gpio = open();
  int level = 1;
  for (int i = 0; i < 41; ++i) {  // 41 edges: the 16-event queue loses the last 25
    level ^= 1;
    chips_->drive("gpiochip0", 4, level, 100 * kMs + i * 100'000);
  }
  ASSERT_EQ(level, 0);
  EXPECT_GT(chips_->line("gpiochip0", 4).events_lost, 0U);
  EXPECT_TRUE(poll(*gpio, 110 * kMs).empty());
  EXPECT_EQ(gpio->stats().resyncs, 1U);
  const auto events = poll(*gpio, 121 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_TRUE(events[0].active);
  EXPECT_TRUE(gpio->active(GpioLine::kEstop));
}

TEST_F(GpiodLinesTest, EdgeReadsPerPollAreBounded) {
  chips_->line("gpiochip0", 5).queue_capacity = 1000;
  auto gpio = open();
  for (int i = 0; i < 100; ++i) chips_->drive("gpiochip0", 5, (i + 1) % 2, 100 * kMs + i);
  poll(*gpio, 101 * kMs);
  EXPECT_EQ(gpio->stats().edges, static_cast<uint64_t>(GpiodLines::kMaxEdgesPerPoll));
  EXPECT_EQ(gpio->stats().capped_polls, 1U);
  EXPECT_EQ(gpio->stats().resyncs, 0U);  // no false repair while edges are still queued
  poll(*gpio, 102 * kMs);
  EXPECT_EQ(gpio->stats().edges, 100U);
  const auto events = poll(*gpio, 120 * kMs);  // last edge (i = 99) is low
  EXPECT_TRUE(events.empty());
  EXPECT_FALSE(gpio->active(GpioLine::kTeachButton));
}

TEST_F(GpiodLinesTest, EventTimestampAheadOfTheLoopClockIsTakenAsNow) {
  auto gpio = open();
  chips_->drive("gpiochip0", 4, 0, 1'700'000'000'000'000'000);  // CLOCK_REALTIME stamp
  EXPECT_TRUE(poll(*gpio, 100 * kMs).empty());
  const auto events = poll(*gpio, 110 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].timestamp_ns, 100 * kMs);
}

TEST_F(GpiodLinesTest, SetsOutputsAndLeavesThemSafeWhenClosed) {
  auto gpio = open();
  auto& led = chips_->line("gpiochip0", 6);
  gpio->set(GpioLine::kStatusLed, true);
  EXPECT_EQ(led.value, 1);
  gpio->set(GpioLine::kStatusLed, true);  // unchanged: no second write
  EXPECT_EQ(led.writes, 1U);
  gpio->set(GpioLine::kStatusLed, false);
  EXPECT_EQ(led.value, 0);
  gpio->set(GpioLine::kCameraTrigger, true);
  EXPECT_EQ(chips_->line("gpiochip1", 2).value, 1);
  gpio->set(GpioLine::kEstop, true);  // an input: ignored
  EXPECT_EQ(chips_->line("gpiochip0", 4).request_type, GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES);
  gpio.reset();
  EXPECT_EQ(chips_->line("gpiochip1", 2).value, 0);
}

TEST_F(GpiodLinesTest, ActiveLowOutputStartsHighAndInvertsWrites) {
  options_.active_low[2] = true;  // LED wired to sink current
  auto gpio = open();
  auto& led = chips_->line("gpiochip0", 6);
  EXPECT_EQ(led.value, 1);  // off
  gpio->set(GpioLine::kStatusLed, true);
  EXPECT_EQ(led.value, 0);
}

TEST_F(GpiodLinesTest, ActiveHighEstopWhenConfiguredSo) {
  options_.active_low[0] = false;
  chips_->line("gpiochip0", 4).value = 0;
  auto gpio = open();
  EXPECT_FALSE(gpio->active(GpioLine::kEstop));
  chips_->drive("gpiochip0", 4, 1, 100 * kMs);
  const auto events = poll(*gpio, 111 * kMs);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_TRUE(events[0].active);
}

TEST_F(GpiodLinesTest, FailingWriteIsCountedAndRetried) {
  auto gpio = open();
  auto& led = chips_->line("gpiochip0", 6);
  led.write_errno = EIO;
  gpio->set(GpioLine::kStatusLed, true);
  EXPECT_EQ(gpio->stats().write_errors, 1U);
  EXPECT_EQ(led.value, 0);
  led.write_errno = 0;
  gpio->set(GpioLine::kStatusLed, true);
  EXPECT_EQ(led.value, 1);
}

TEST_F(GpiodLinesTest, FailingReadIsCountedAndKeepsTheLastLevel) {
  auto gpio = open();
  chips_->drive("gpiochip0", 4, 0, 100 * kMs);
  ASSERT_EQ(poll(*gpio, 120 * kMs).size(), 1U);
  chips_->line("gpiochip0", 4).read_errno = EIO;
  EXPECT_TRUE(poll(*gpio, 130 * kMs).empty());
  EXPECT_GE(gpio->stats().read_errors, 1U);
  EXPECT_TRUE(gpio->active(GpioLine::kEstop));
  chips_->line("gpiochip0", 4).read_errno = 0;
  chips_->drive("gpiochip0", 4, 1, 140 * kMs);
  EXPECT_EQ(poll(*gpio, 160 * kMs).size(), 1U);
}

TEST_F(GpiodLinesTest, EventsBeyondTheCallersBufferWaitForTheNextPoll) {
  auto gpio = open();
  chips_->drive("gpiochip0", 4, 0, 100 * kMs);
  chips_->drive("gpiochip0", 5, 1, 100 * kMs);
  std::array<GpioEvent, 1> one{};
  ASSERT_EQ(gpio->poll_events(one, 120 * kMs), 1U);
  EXPECT_EQ(one[0].line, GpioLine::kEstop);
  ASSERT_EQ(gpio->poll_events(one, 121 * kMs), 1U);
  EXPECT_EQ(one[0].line, GpioLine::kTeachButton);
  EXPECT_EQ(gpio->poll_events(one, 122 * kMs), 0U);
}

}  // namespace
}  // namespace scooter::drivers
