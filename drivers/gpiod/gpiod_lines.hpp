// The gpiod backend of GpioLines: the configured lines of one or more GPIO chips, requested
// through libgpiod 1.6 with consumer "scooterd". Inputs use both-edge events read without
// blocking, then software debounce; outputs start at their safe (inactive) level.
#pragma once

#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "drivers/gpio_backend.hpp"
#include "drivers/gpio_debounce.hpp"
#include "drivers/gpio_lines.hpp"
#include "drivers/gpiod/gpiod_api.hpp"
#include "rt/log.hpp"

namespace scooter::drivers::gpiod {

inline constexpr const char* kConsumer = "scooterd";

struct GpiodStats {
  uint64_t edges = 0;           // kernel edge events read
  uint64_t resyncs = 0;         // level read disagreed with the edges (kernel queue overflowed)
  uint64_t read_errors = 0;     // event or value reads that failed
  uint64_t write_errors = 0;    // output writes that failed
  uint64_t events_dropped = 0;  // debounced events lost because poll_events() was not called
  uint64_t capped_polls = 0;    // polls that stopped at the per-poll edge bound
};

class GpiodLines final : public GpioLines {
 public:
  // Edge events read per input and poll at most: keeps sense() bounded under a bouncing or
  // chattering input; the rest stay queued in the kernel for the next cycle.
  static constexpr int kMaxEdgesPerPoll = 64;

  // Opens the chips and requests the lines. Throws std::runtime_error naming the line,
  // chip and offset on a missing chip, an offset out of range or a busy line;
  // std::invalid_argument on a malformed line spec.
  GpiodLines(const GpioOptions& options, std::shared_ptr<GpiodApi> api, int64_t now_ns);
  ~GpiodLines() override;
  GpiodLines(const GpiodLines&) = delete;
  GpiodLines& operator=(const GpiodLines&) = delete;

  size_t poll_events(std::span<GpioEvent> out, int64_t now_ns) override;
  bool active(GpioLine line) const override;
  void set(GpioLine line, bool active) override;
  bool has(GpioLine line) const override;

  GpiodStats stats() const;

 private:
  struct Line {
    GpioLineSpec spec;
    std::string where;  // "gpiochip0:17" with the chip's canonical name
    bool active_low = false;
    gpiod_line* handle = nullptr;
    int event_fd = -1;
    Debouncer debouncer;
    bool output_active = false;
  };

  void open_line(GpioLine id, const GpioOptions& options, int64_t now_ns);
  gpiod_chip* open_chip(GpioLine id, const GpioLineSpec& spec);
  void read_input(GpioLine id, Line& line, int64_t now_ns);
  void release_all();

  std::shared_ptr<GpiodApi> api_;
  std::vector<std::pair<std::string, gpiod_chip*>> chips_;  // by the descriptor as configured
  std::array<Line, kGpioLineCount> lines_;
  GpioEventQueue queue_;
  GpiodStats stats_;
  rt::RateLimiter read_error_log_;
  rt::RateLimiter write_error_log_;
  rt::RateLimiter resync_log_;
};

}  // namespace scooter::drivers::gpiod
