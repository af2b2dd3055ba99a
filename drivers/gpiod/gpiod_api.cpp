// GpiodApi's default: a one-line forward to libgpiod 1.6 (and fcntl) per call.
#include "drivers/gpiod/gpiod_api.hpp"

#include <fcntl.h>

namespace scooter::drivers::gpiod {
namespace {

class SystemGpiodApi final : public GpiodApi {
 public:
  gpiod_chip* chip_open_lookup(const char* descr) override {
    return ::gpiod_chip_open_lookup(descr);
  }
  void chip_close(gpiod_chip* chip) override { ::gpiod_chip_close(chip); }
  const char* chip_name(gpiod_chip* chip) override { return ::gpiod_chip_name(chip); }
  unsigned chip_num_lines(gpiod_chip* chip) override { return ::gpiod_chip_num_lines(chip); }
  gpiod_line* chip_get_line(gpiod_chip* chip, unsigned offset) override {
    return ::gpiod_chip_get_line(chip, offset);
  }
  const char* line_consumer(gpiod_line* line) override { return ::gpiod_line_consumer(line); }
  int line_request(gpiod_line* line, const gpiod_line_request_config* config,
                   int default_val) override {
    return ::gpiod_line_request(line, config, default_val);
  }
  void line_release(gpiod_line* line) override { ::gpiod_line_release(line); }
  int line_get_value(gpiod_line* line) override { return ::gpiod_line_get_value(line); }
  int line_set_value(gpiod_line* line, int value) override {
    return ::gpiod_line_set_value(line, value);
  }
  int line_event_get_fd(gpiod_line* line) override { return ::gpiod_line_event_get_fd(line); }
  int set_nonblocking(int fd) override {
    const int flags = ::fcntl(fd, F_GETFL);
    if (flags < 0) return -1;
    return ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
  }
  int line_event_read_fd(int fd, gpiod_line_event* event) override {
    return ::gpiod_line_event_read_fd(fd, event);
  }
};

}  // namespace

std::shared_ptr<GpiodApi> system_gpiod_api() {
  return std::make_shared<SystemGpiodApi>();
}

}  // namespace scooter::drivers::gpiod
