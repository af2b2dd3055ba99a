// Choosing and opening a GPIO backend (DESIGN.md section 5) from plain options: one
// "CHIP:OFFSET" or "none" per line, a debounce time and the backend name. The config
// layer fills GpioOptions; nothing here knows about config files.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "drivers/gpio_lines.hpp"

namespace scooter::drivers {

// Where a line is wired: chip by name, path, label or number (as gpiod_chip_open_lookup
// accepts: "gpiochip0", "/dev/gpiochip0", "pinctrl-bcm2711", "0") and the line offset.
struct GpioLineSpec {
  bool configured = false;  // false for "none"
  std::string chip;
  unsigned offset = 0;
};

// Parses "CHIP:OFFSET" or "none" for `line`; throws std::invalid_argument naming the line,
// the text and what was expected.
GpioLineSpec parse_gpio_line_spec(GpioLine line, std::string_view text);

// The default electrical polarity: the e-stop is active low, every other line active high.
bool default_active_low(GpioLine line);

struct GpioOptions {
  // "gpiod" (the real chips), "mock" (in-process) or "mock:NAME" (shared memory
  // /dev/shm/scooter-gpio-NAME, so that another process can drive the inputs).
  std::string backend = "mock";
  // Per line, indexed by GpioLine: "CHIP:OFFSET" or "none".
  std::array<std::string, kGpioLineCount> lines{"none", "none", "none", "none"};
  // Per line: true when the asserted (logical active) level is electrical low.
  std::array<bool, kGpioLineCount> active_low{true, false, false, false};
  // An input must hold a level this long before it is reported.
  int64_t debounce_ns = 10'000'000;
};

// Opens the backend named in options. Throws std::invalid_argument for an unknown backend
// or a malformed line, std::runtime_error for a device problem (missing chip, busy line),
// each message naming the line, chip and offset concerned.
std::unique_ptr<GpioLines> open_gpio_lines(const GpioOptions& options);

inline constexpr int index_of(GpioLine line) {
  return static_cast<int>(line);
}
inline constexpr bool is_input(GpioLine line) {
  return line == GpioLine::kEstop || line == GpioLine::kTeachButton;
}

}  // namespace scooter::drivers
