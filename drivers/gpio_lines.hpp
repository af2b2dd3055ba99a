// The GPIO lines of DESIGN.md section 5 as the loop sees them: named inputs with
// debounced edge events and a level read, named outputs. Backends: gpiod, mock.
#pragma once

#include <cstdint>
#include <span>

namespace scooter::drivers {

enum class GpioLine : uint8_t { kEstop, kTeachButton, kStatusLed, kCameraTrigger };
inline constexpr int kGpioLineCount = 4;

const char* to_string(GpioLine line);

// A debounced change of an input's logical level (active = asserted, whatever the
// electrical polarity: the e-stop is active low).
struct GpioEvent {
  GpioLine line = GpioLine::kEstop;
  bool active = false;
  int64_t timestamp_ns = 0;
};

class GpioLines {
 public:
  virtual ~GpioLines() = default;

  // Debounced input events since the last call, at most out.size(); never blocks.
  virtual size_t poll_events(std::span<GpioEvent> out, int64_t now_ns) = 0;
  // Debounced logical level of an input (false for a line configured "none").
  virtual bool active(GpioLine line) const = 0;
  // Sets an output's logical level; ignored for a line configured "none".
  virtual void set(GpioLine line, bool active) = 0;
  // True when the line is configured (not "none").
  virtual bool has(GpioLine line) const = 0;
};

}  // namespace scooter::drivers
