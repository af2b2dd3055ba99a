// Line names, "CHIP:OFFSET" parsing and the backend factory for GpioLines.
#include "drivers/gpio_lines.hpp"

#include <charconv>
#include <ctime>
#include <stdexcept>

#include "drivers/gpio_backend.hpp"
#include "drivers/gpiod/gpiod_lines.hpp"
#include "drivers/mock/gpio_mock.hpp"

namespace scooter::drivers {
namespace {

int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

[[noreturn]] void bad_spec(GpioLine line, std::string_view text, const std::string& why) {
  throw std::invalid_argument("gpio: " + std::string(to_string(line)) + " = '" + std::string(text) +
                              "': " + why + "; expected CHIP:OFFSET (e.g. gpiochip0:17) or none");
}

}  // namespace

const char* to_string(GpioLine line) {
  switch (line) {
    case GpioLine::kEstop:
      return "estop";
    case GpioLine::kTeachButton:
      return "teach_button";
    case GpioLine::kStatusLed:
      return "status_led";
    case GpioLine::kCameraTrigger:
      return "camera_trigger";
  }
  return "unknown";
}

bool default_active_low(GpioLine line) {
  return line == GpioLine::kEstop;
}

GpioLineSpec parse_gpio_line_spec(GpioLine line, std::string_view text) {
  if (text == "none") return {};
  const size_t colon = text.rfind(':');
  if (text.empty()) bad_spec(line, text, "empty");
  if (colon == std::string_view::npos) bad_spec(line, text, "no ':' between chip and offset");
  const std::string_view chip = text.substr(0, colon);
  const std::string_view offset = text.substr(colon + 1);
  if (chip.empty()) bad_spec(line, text, "the chip is empty");
  if (offset.empty()) bad_spec(line, text, "the offset is empty");
  unsigned value = 0;
  const auto [end, err] = std::from_chars(offset.data(), offset.data() + offset.size(), value);
  if (err == std::errc::result_out_of_range || (err == std::errc{} && value > 65535)) {
    bad_spec(line, text, "offset '" + std::string(offset) + "' is out of range 0-65535");
  }
  if (err != std::errc{} || end != offset.data() + offset.size()) {
    bad_spec(line, text, "offset '" + std::string(offset) + "' is not a number");
  }
  return GpioLineSpec{true, std::string(chip), value};
}

std::unique_ptr<GpioLines> open_gpio_lines(const GpioOptions& options) {
  const std::string& backend = options.backend;
  if (options.debounce_ns < 0 || options.debounce_ns > 1'000'000'000) {
    throw std::invalid_argument("gpio: debounce time " + std::to_string(options.debounce_ns) +
                                " ns is out of range: expected 0-1000 ms");
  }
  if (backend == "gpiod") {
    return std::make_unique<gpiod::GpiodLines>(options, gpiod::system_gpiod_api(), monotonic_ns());
  }
  if (backend == "mock") return std::make_unique<mock::MockGpioLines>(options, monotonic_ns());
  if (backend.starts_with("mock:")) {
    return std::make_unique<mock::MockGpioLines>(options, backend.substr(5), monotonic_ns());
  }
  throw std::invalid_argument("gpio: unknown backend '" + backend +
                              "': expected gpiod, mock or mock:NAME");
}

}  // namespace scooter::drivers
