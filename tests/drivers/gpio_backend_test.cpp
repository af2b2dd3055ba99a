// Choosing a GPIO backend and parsing "CHIP:OFFSET": every malformed option is an error
// that names the line, the text and what was expected.
#include "drivers/gpio_backend.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "drivers/mock/gpio_mock.hpp"

namespace scooter::drivers {
namespace {

std::string spec_error(GpioLine line, const std::string& text) {
  try {
    parse_gpio_line_spec(line, text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(GpioBackend, ParsesChipAndOffset) {
  const GpioLineSpec spec = parse_gpio_line_spec(GpioLine::kEstop, "gpiochip0:17");
  EXPECT_TRUE(spec.configured);
  EXPECT_EQ(spec.chip, "gpiochip0");
  EXPECT_EQ(spec.offset, 17U);
  EXPECT_EQ(parse_gpio_line_spec(GpioLine::kEstop, "/dev/gpiochip1:3").chip, "/dev/gpiochip1");
  EXPECT_FALSE(parse_gpio_line_spec(GpioLine::kEstop, "none").configured);
}

TEST(GpioBackend, MalformedLineSpecsNameLineTextAndExpectation) {
  struct Case {
    const char* text;
    const char* why;
  };
  for (const Case& c :
       {Case{"", "empty"}, Case{"gpiochip0", "no ':'"}, Case{":4", "the chip is empty"},
        Case{"gpiochip0:", "offset is empty"}, Case{"gpiochip0:x4", "offset 'x4' is not a number"},
        Case{"gpiochip0:4a", "offset '4a' is not a number"},
        Case{"gpiochip0:-1", "offset '-1' is not a number"},
        Case{"gpiochip0:70000", "out of range 0-65535"},
        Case{"gpiochip0:99999999999", "out of range 0-65535"}}) {
    const std::string error = spec_error(GpioLine::kTeachButton, c.text);
    EXPECT_NE(error.find(std::string("teach_button = '") + c.text + "'"), std::string::npos)
        << error;
    EXPECT_NE(error.find(c.why), std::string::npos) << c.text << ": " << error;
    EXPECT_NE(error.find("expected CHIP:OFFSET (e.g. gpiochip0:17) or none"), std::string::npos)
        << error;
  }
}

TEST(GpioBackend, UnknownBackendIsAnError) {
  GpioOptions options;
  options.backend = "sysfs";
  try {
    open_gpio_lines(options);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "gpio: unknown backend 'sysfs': expected gpiod, mock or mock:NAME");
  }
}

TEST(GpioBackend, BadSharedNameIsAnError) {
  GpioOptions options;
  options.backend = "mock:../etc";
  try {
    open_gpio_lines(options);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'../etc'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("expected 1-64 characters"), std::string::npos);
  }
}

TEST(GpioBackend, NegativeDebounceIsAnError) {
  GpioOptions options;
  options.debounce_ns = -1;
  EXPECT_THROW(open_gpio_lines(options), std::invalid_argument);
}

TEST(GpioBackend, MockBackendValidatesItsLinesToo) {
  GpioOptions options;
  options.lines[2] = "led";
  try {
    open_gpio_lines(options);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("status_led = 'led'"), std::string::npos) << e.what();
  }
}

TEST(GpioBackend, OpensTheMockBackend) {
  GpioOptions options;
  options.lines[0] = "gpiochip0:4";
  auto gpio = open_gpio_lines(options);
  ASSERT_NE(dynamic_cast<mock::MockGpioLines*>(gpio.get()), nullptr);
  EXPECT_TRUE(gpio->has(GpioLine::kEstop));
  EXPECT_FALSE(gpio->has(GpioLine::kStatusLed));
}

// Through real libgpiod: a chip that does not exist on this machine (or any).
TEST(GpioBackend, GpiodBackendReportsAMissingChipThroughLibgpiod) {
  GpioOptions options;
  options.backend = "gpiod";
  options.lines[0] = "scooter-no-such-chip:17";
  try {
    open_gpio_lines(options);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string error = e.what();
    EXPECT_NE(error.find("estop = 'scooter-no-such-chip:17'"), std::string::npos) << error;
    EXPECT_NE(error.find("cannot open GPIO chip 'scooter-no-such-chip'"), std::string::npos)
        << error;
  }
}

TEST(GpioBackend, LineNames) {
  EXPECT_STREQ(to_string(GpioLine::kEstop), "estop");
  EXPECT_STREQ(to_string(GpioLine::kTeachButton), "teach_button");
  EXPECT_STREQ(to_string(GpioLine::kStatusLed), "status_led");
  EXPECT_STREQ(to_string(GpioLine::kCameraTrigger), "camera_trigger");
  EXPECT_TRUE(default_active_low(GpioLine::kEstop));
  EXPECT_FALSE(default_active_low(GpioLine::kTeachButton));
}

}  // namespace
}  // namespace scooter::drivers
