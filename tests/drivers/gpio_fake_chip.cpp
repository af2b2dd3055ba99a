// The fake GPIO chips: kernel-like line state and faults behind the gpiod seam.
#include "gpio_fake_chip.hpp"

#include <cerrno>
#include <stdexcept>

namespace scooter::drivers::testing {
namespace {

bool is_event_request(int type) {
  return type == GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES ||
         type == GPIOD_LINE_REQUEST_EVENT_RISING_EDGE ||
         type == GPIOD_LINE_REQUEST_EVENT_FALLING_EDGE;
}

}  // namespace

void FakeGpioChips::add_chip(const std::string& name, const std::string& label, unsigned lines) {
  auto chip = std::make_unique<Chip>();
  chip->name = name;
  chip->label = label;
  chip->lines.resize(lines);
  for (unsigned i = 0; i < lines; ++i) chip->lines[i].offset = i;
  chips_.push_back(std::move(chip));
}

FakeGpioChips::Line& FakeGpioChips::line(const std::string& chip, unsigned offset) {
  for (auto& c : chips_) {
    if (c->name == chip) return c->lines.at(offset);
  }
  throw std::out_of_range("fake gpio: no chip " + chip);
}

void FakeGpioChips::occupy(const std::string& chip, unsigned offset, const std::string& consumer) {
  line(chip, offset).consumer = consumer;
}

void FakeGpioChips::drive(const std::string& chip, unsigned offset, int value, int64_t t_ns) {
  Line& l = line(chip, offset);
  if (l.value == value) return;
  l.value = value;
  if (l.consumer.empty() || !is_event_request(l.request_type)) return;
  const bool rising = value != 0;
  if ((l.request_type == GPIOD_LINE_REQUEST_EVENT_RISING_EDGE && !rising) ||
      (l.request_type == GPIOD_LINE_REQUEST_EVENT_FALLING_EDGE && rising)) {
    return;
  }
  if (l.events.size() >= l.queue_capacity) {
    ++l.events_lost;  // the kernel's kfifo is full: the new edge is lost
    return;
  }
  gpiod_line_event event{};
  event.ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  event.ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  event.event_type = rising ? GPIOD_LINE_EVENT_RISING_EDGE : GPIOD_LINE_EVENT_FALLING_EDGE;
  l.events.push_back(event);
}

int FakeGpioChips::open_handles() const {
  int n = 0;
  for (const auto& c : chips_) n += c->open_handles;
  return n;
}

int FakeGpioChips::lines_held_by(const std::string& consumer) const {
  int n = 0;
  for (const auto& c : chips_) {
    for (const Line& l : c->lines) n += l.consumer == consumer ? 1 : 0;
  }
  return n;
}

gpiod_chip* FakeGpioChips::chip_open_lookup(const char* descr) {
  const std::string d = descr;
  for (size_t i = 0; i < chips_.size(); ++i) {
    Chip& c = *chips_[i];
    if (d == c.name || d == "/dev/" + c.name || d == c.label || d == std::to_string(i)) {
      ++c.open_handles;
      return reinterpret_cast<gpiod_chip*>(&c);
    }
  }
  errno = ENOENT;
  return nullptr;
}

void FakeGpioChips::chip_close(gpiod_chip* chip) {
  Chip& c = of(chip);
  if (c.open_handles <= 0) throw std::logic_error("fake gpio: chip closed twice: " + c.name);
  --c.open_handles;
}

const char* FakeGpioChips::chip_name(gpiod_chip* chip) {
  return of(chip).name.c_str();
}

unsigned FakeGpioChips::chip_num_lines(gpiod_chip* chip) {
  return static_cast<unsigned>(of(chip).lines.size());
}

gpiod_line* FakeGpioChips::chip_get_line(gpiod_chip* chip, unsigned offset) {
  Chip& c = of(chip);
  if (offset >= c.lines.size()) {
    errno = EINVAL;
    return nullptr;
  }
  return reinterpret_cast<gpiod_line*>(&c.lines[offset]);
}

const char* FakeGpioChips::line_consumer(gpiod_line* line) {
  const Line& l = of(line);
  return l.consumer.empty() ? nullptr : l.consumer.c_str();
}

int FakeGpioChips::line_request(gpiod_line* line, const gpiod_line_request_config* config,
                                int default_val) {
  Line& l = of(line);
  if (!l.consumer.empty()) {
    errno = EBUSY;
    return -1;
  }
  l.consumer = config->consumer != nullptr ? config->consumer : "?";
  l.request_type = config->request_type;
  l.request_flags = config->flags;
  if (config->request_type == GPIOD_LINE_REQUEST_DIRECTION_OUTPUT) l.value = default_val;
  if (is_event_request(config->request_type)) {
    l.fd = next_fd_++;
    l.nonblocking = false;
  }
  return 0;
}

void FakeGpioChips::line_release(gpiod_line* line) {
  Line& l = of(line);
  l.consumer.clear();
  l.request_type = 0;
  l.fd = -1;
  l.nonblocking = false;
  l.events.clear();
}

int FakeGpioChips::line_get_value(gpiod_line* line) {
  Line& l = of(line);
  if (l.consumer.empty()) {
    errno = EPERM;
    return -1;
  }
  if (l.read_errno != 0) {
    errno = l.read_errno;
    return -1;
  }
  return l.value;
}

int FakeGpioChips::line_set_value(gpiod_line* line, int value) {
  Line& l = of(line);
  if (l.consumer.empty() || l.request_type != GPIOD_LINE_REQUEST_DIRECTION_OUTPUT) {
    errno = EPERM;
    return -1;
  }
  if (l.write_errno != 0) {
    errno = l.write_errno;
    return -1;
  }
  l.value = value;
  ++l.writes;
  return 0;
}

int FakeGpioChips::line_event_get_fd(gpiod_line* line) {
  Line& l = of(line);
  if (l.fd < 0) errno = EPERM;
  return l.fd;
}

FakeGpioChips::Line* FakeGpioChips::by_fd(int fd) {
  for (auto& c : chips_) {
    for (Line& l : c->lines) {
      if (l.fd == fd && fd >= 0) return &l;
    }
  }
  return nullptr;
}

int FakeGpioChips::set_nonblocking(int fd) {
  Line* l = by_fd(fd);
  if (l == nullptr) {
    errno = EBADF;
    return -1;
  }
  l->nonblocking = true;
  return 0;
}

int FakeGpioChips::line_event_read_fd(int fd, gpiod_line_event* event) {
  Line* l = by_fd(fd);
  if (l == nullptr) {
    errno = EBADF;
    return -1;
  }
  if (l->read_errno != 0) {
    errno = l->read_errno;
    return -1;
  }
  if (l->events.empty()) {
    // A blocking fd would hang here, in the loop: recorded so tests can fail on it.
    if (!l->nonblocking) ++blocking_reads_;
    errno = EAGAIN;
    return -1;
  }
  *event = l->events.front();
  l->events.pop_front();
  return 0;
}

}  // namespace scooter::drivers::testing
