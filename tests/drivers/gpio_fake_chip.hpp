// A fake set of GPIO chips behind the gpiod seam, keeping what the kernel keeps: lines, who
// requested them and how, electrical values, a bounded edge-event queue per line (16 like
// the kernel's, overflowing edges lost) and event fds; and injecting faults: a missing
// chip, a line held by another consumer, bouncing inputs, failing reads and writes.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "drivers/gpiod/gpiod_api.hpp"

namespace scooter::drivers::testing {

class FakeGpioChips final : public gpiod::GpiodApi {
 public:
  struct Line {
    unsigned offset = 0;
    std::string consumer;  // empty when free
    int request_type = 0;
    int request_flags = 0;
    int value = 0;  // electrical
    std::deque<gpiod_line_event> events;
    size_t queue_capacity = 16;
    uint64_t events_lost = 0;
    int fd = -1;
    bool nonblocking = false;
    int read_errno = 0;   // non-zero: event and value reads fail with it
    int write_errno = 0;  // non-zero: value writes fail with it
    uint64_t writes = 0;
  };
  struct Chip {
    std::string name;
    std::string label;
    std::vector<Line> lines;
    int open_handles = 0;
  };

  void add_chip(const std::string& name, const std::string& label, unsigned lines);
  // Another consumer holds the line (a busy line).
  void occupy(const std::string& chip, unsigned offset, const std::string& consumer);
  // The electrical level becomes `value` at t_ns; a requested event line queues an edge.
  void drive(const std::string& chip, unsigned offset, int value, int64_t t_ns);
  Line& line(const std::string& chip, unsigned offset);

  int open_handles() const;
  int lines_held_by(const std::string& consumer) const;
  uint64_t blocking_reads() const { return blocking_reads_; }

  // gpiod::GpiodApi
  gpiod_chip* chip_open_lookup(const char* descr) override;
  void chip_close(gpiod_chip* chip) override;
  const char* chip_name(gpiod_chip* chip) override;
  unsigned chip_num_lines(gpiod_chip* chip) override;
  gpiod_line* chip_get_line(gpiod_chip* chip, unsigned offset) override;
  const char* line_consumer(gpiod_line* line) override;
  int line_request(gpiod_line* line, const gpiod_line_request_config* config,
                   int default_val) override;
  void line_release(gpiod_line* line) override;
  int line_get_value(gpiod_line* line) override;
  int line_set_value(gpiod_line* line, int value) override;
  int line_event_get_fd(gpiod_line* line) override;
  int set_nonblocking(int fd) override;
  int line_event_read_fd(int fd, gpiod_line_event* event) override;

 private:
  static Line& of(gpiod_line* line) { return *reinterpret_cast<Line*>(line); }
  static Chip& of(gpiod_chip* chip) { return *reinterpret_cast<Chip*>(chip); }
  Line* by_fd(int fd);

  std::vector<std::unique_ptr<Chip>> chips_;
  int next_fd_ = 100;
  uint64_t blocking_reads_ = 0;
};

}  // namespace scooter::drivers::testing
