// The gpiod backend: start-up requests every configured line (errors name line, chip and
// offset); each poll drains the non-blocking event fds, checks the level against the edges
// seen, and feeds the debouncers. Nothing after start-up allocates or blocks.
#include "drivers/gpiod/gpiod_lines.hpp"

#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <utility>

namespace scooter::drivers::gpiod {
namespace {

std::string errno_text(int err) {
  return std::string(std::strerror(err));
}

int64_t to_ns(const timespec& ts) {
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + static_cast<int64_t>(ts.tv_nsec);
}

int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return to_ns(ts);
}

}  // namespace

GpiodLines::GpiodLines(const GpioOptions& options, std::shared_ptr<GpiodApi> api, int64_t now_ns)
    : api_(std::move(api)) {
  if (!api_) throw std::invalid_argument("gpio: gpiod backend needs a GpiodApi");
  try {
    for (int i = 0; i < kGpioLineCount; ++i) open_line(static_cast<GpioLine>(i), options, now_ns);
  } catch (...) {
    release_all();
    throw;
  }
}

GpiodLines::~GpiodLines() {
  release_all();
}

gpiod_chip* GpiodLines::open_chip(GpioLine id, const GpioLineSpec& spec) {
  for (auto& [descr, chip] : chips_) {
    if (descr == spec.chip) return chip;
  }
  errno = 0;
  gpiod_chip* chip = api_->chip_open_lookup(spec.chip.c_str());
  if (chip == nullptr) {
    const int err = errno != 0 ? errno : ENOENT;
    throw std::runtime_error("gpio: " + std::string(to_string(id)) + " = '" + spec.chip + ":" +
                             std::to_string(spec.offset) + "': cannot open GPIO chip '" +
                             spec.chip + "': " + errno_text(err) +
                             " (expected a chip name, path, label or number; `gpioinfo` lists "
                             "the chips)");
  }
  chips_.emplace_back(spec.chip, chip);
  return chip;
}

void GpiodLines::open_line(GpioLine id, const GpioOptions& options, int64_t now_ns) {
  const int i = index_of(id);
  Line& line = lines_[static_cast<size_t>(i)];
  line.spec = parse_gpio_line_spec(id, options.lines[static_cast<size_t>(i)]);
  line.active_low = options.active_low[static_cast<size_t>(i)];
  if (!line.spec.configured) return;
  const std::string name = to_string(id);

  gpiod_chip* chip = open_chip(id, line.spec);
  const char* chip_name = api_->chip_name(chip);
  line.where = std::string(chip_name != nullptr ? chip_name : line.spec.chip.c_str()) + ":" +
               std::to_string(line.spec.offset);
  for (int j = 0; j < i; ++j) {
    const Line& other = lines_[static_cast<size_t>(j)];
    if (other.spec.configured && other.where == line.where) {
      throw std::runtime_error("gpio: " + std::string(to_string(static_cast<GpioLine>(j))) +
                               " and " + name + " are both configured as " + line.where +
                               " (expected one line per function)");
    }
  }
  const unsigned count = api_->chip_num_lines(chip);
  if (line.spec.offset >= count) {
    throw std::runtime_error(
        "gpio: " + name + " = '" + line.spec.chip + ":" + std::to_string(line.spec.offset) +
        "': offset " + std::to_string(line.spec.offset) + " is out of range for chip " +
        std::string(chip_name != nullptr ? chip_name : "?") + " (" + std::to_string(count) +
        " lines, offsets 0-" + std::to_string(count == 0 ? 0 : count - 1) + ")");
  }
  errno = 0;
  line.handle = api_->chip_get_line(chip, line.spec.offset);
  if (line.handle == nullptr) {
    throw std::runtime_error("gpio: " + name + ": cannot get line " + line.where + ": " +
                             errno_text(errno != 0 ? errno : EINVAL));
  }

  const bool input = is_input(id);
  gpiod_line_request_config config{};
  config.consumer = kConsumer;
  config.request_type =
      input ? GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES : GPIOD_LINE_REQUEST_DIRECTION_OUTPUT;
  config.flags = 0;  // polarity is applied here, so edges and levels stay electrical
  // Safe initial value: outputs start inactive (LED off, trigger low).
  const int initial = line.active_low ? 1 : 0;
  errno = 0;
  if (api_->line_request(line.handle, &config, input ? 0 : initial) != 0) {
    const int err = errno;
    gpiod_line* failed = line.handle;
    line.handle = nullptr;  // not ours: never released by us
    if (err == EBUSY) {
      const char* consumer = api_->line_consumer(failed);
      throw std::runtime_error(
          "gpio: " + name + ": line " + line.where + " is busy (used by " +
          (consumer != nullptr && *consumer != '\0' ? "'" + std::string(consumer) + "'"
                                                    : std::string("another consumer")) +
          "); expected a free line: check `gpioinfo " + line.spec.chip + "` and the device tree");
    }
    throw std::runtime_error("gpio: " + name + ": requesting line " + line.where +
                             (input ? " as input with both-edge events" : " as output") +
                             " failed: " + errno_text(err));
  }
  if (!input) {
    line.output_active = false;
    return;
  }
  line.event_fd = api_->line_event_get_fd(line.handle);
  if (line.event_fd < 0 || api_->set_nonblocking(line.event_fd) != 0) {
    throw std::runtime_error("gpio: " + name + ": cannot get a non-blocking event fd for line " +
                             line.where + ": " + errno_text(errno));
  }
  const int value = api_->line_get_value(line.handle);
  if (value < 0) {
    throw std::runtime_error("gpio: " + name + ": cannot read line " + line.where + ": " +
                             errno_text(errno));
  }
  line.debouncer = Debouncer(options.debounce_ns, (value != 0) != line.active_low, now_ns);
}

void GpiodLines::release_all() {
  for (int i = 0; i < kGpioLineCount; ++i) {
    Line& line = lines_[static_cast<size_t>(i)];
    if (line.handle == nullptr) continue;
    if (!is_input(static_cast<GpioLine>(i))) {
      api_->line_set_value(line.handle, line.active_low ? 1 : 0);  // leave it safe
    }
    api_->line_release(line.handle);
    line.handle = nullptr;
    line.event_fd = -1;
  }
  for (auto& [descr, chip] : chips_) api_->chip_close(chip);
  chips_.clear();
}

void GpiodLines::read_input(GpioLine id, Line& line, int64_t now_ns) {
  const auto emit = [&](const std::optional<SettledLevel>& settled) {
    if (settled) queue_.push(GpioEvent{id, settled->active, settled->since_ns});
  };
  bool drained = false;
  bool failed = false;
  for (int n = 0; n < kMaxEdgesPerPoll; ++n) {
    gpiod_line_event event{};
    errno = 0;
    if (api_->line_event_read_fd(line.event_fd, &event) != 0) {
      if (errno == EAGAIN) {  // EWOULDBLOCK is the same value on Linux
        drained = true;
      } else {
        failed = true;
        ++stats_.read_errors;
        if (auto count = read_error_log_.allow(now_ns)) {
          spdlog::warn("gpio: reading events of {} ({}) failed: {} ({} such errors)", to_string(id),
                       line.where, std::strerror(errno), *count);
        }
      }
      break;
    }
    ++stats_.edges;
    const bool high = event.event_type == GPIOD_LINE_EVENT_RISING_EDGE;
    // Kernel timestamps are CLOCK_MONOTONIC from Linux 5.7 on; one that lies ahead of the
    // loop's clock (older kernels stamp CLOCK_REALTIME) is taken as now.
    const int64_t t_ns = std::min(to_ns(event.ts), now_ns);
    emit(line.debouncer.feed(high != line.active_low, t_ns));
  }
  if (!drained && !failed) {
    ++stats_.capped_polls;
  } else if (drained) {
    // Every queued edge is in: the level must agree, unless the kernel's event queue
    // overflowed (a chattering contact) and lost the last edge.
    const int value = api_->line_get_value(line.handle);
    if (value < 0) {
      ++stats_.read_errors;
      if (auto count = read_error_log_.allow(now_ns)) {
        spdlog::warn("gpio: reading {} ({}) failed: {} ({} such errors)", to_string(id), line.where,
                     std::strerror(errno), *count);
      }
    } else if (const bool level = (value != 0) != line.active_low; level != line.debouncer.raw()) {
      ++stats_.resyncs;
      if (auto count = resync_log_.allow(now_ns)) {
        spdlog::warn("gpio: {} ({}) level disagreed with its edge events, resynchronized ({})",
                     to_string(id), line.where, *count);
      }
      emit(line.debouncer.feed(level, now_ns));
    }
  }
  emit(line.debouncer.settle(now_ns));
}

size_t GpiodLines::poll_events(std::span<GpioEvent> out, int64_t now_ns) {
  for (int i = 0; i < kGpioLineCount; ++i) {
    Line& line = lines_[static_cast<size_t>(i)];
    if (line.event_fd >= 0) read_input(static_cast<GpioLine>(i), line, now_ns);
  }
  stats_.events_dropped = queue_.dropped();
  return queue_.pop(out);
}

bool GpiodLines::active(GpioLine line) const {
  const Line& l = lines_[static_cast<size_t>(index_of(line))];
  return l.event_fd >= 0 && l.debouncer.level();
}

void GpiodLines::set(GpioLine line, bool active) {
  Line& l = lines_[static_cast<size_t>(index_of(line))];
  if (l.handle == nullptr || is_input(line) || l.output_active == active) return;
  if (api_->line_set_value(l.handle, active != l.active_low ? 1 : 0) != 0) {
    ++stats_.write_errors;  // the cached level stays, so the next set() retries
    if (auto count = write_error_log_.allow(monotonic_ns())) {
      spdlog::warn("gpio: setting {} ({}) failed: {} ({} such errors)", to_string(line), l.where,
                   std::strerror(errno), *count);
    }
    return;
  }
  l.output_active = active;
}

bool GpiodLines::has(GpioLine line) const {
  return lines_[static_cast<size_t>(index_of(line))].handle != nullptr;
}

GpiodStats GpiodLines::stats() const {
  GpiodStats stats = stats_;
  stats.events_dropped = queue_.dropped();
  return stats;
}

}  // namespace scooter::drivers::gpiod
