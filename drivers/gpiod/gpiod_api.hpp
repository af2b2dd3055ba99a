// The seam between the gpiod backend and libgpiod 1.6: every library call the driver makes
// goes through GpiodApi, whose default forwards to libgpiod. Tests put a fake chip behind it
// (tests/drivers/gpio_fake_chip.hpp). Calls return what libgpiod returns, errors in errno.
#pragma once

#include <gpiod.h>

#include <memory>

namespace scooter::drivers::gpiod {

class GpiodApi {
 public:
  virtual ~GpiodApi() = default;

  virtual gpiod_chip* chip_open_lookup(const char* descr) = 0;
  virtual void chip_close(gpiod_chip* chip) = 0;
  virtual const char* chip_name(gpiod_chip* chip) = 0;
  virtual unsigned chip_num_lines(gpiod_chip* chip) = 0;
  virtual gpiod_line* chip_get_line(gpiod_chip* chip, unsigned offset) = 0;
  // Consumer of a line as the kernel reported it when the line was looked up (or nullptr).
  virtual const char* line_consumer(gpiod_line* line) = 0;
  virtual int line_request(gpiod_line* line, const gpiod_line_request_config* config,
                           int default_val) = 0;
  virtual void line_release(gpiod_line* line) = 0;
  virtual int line_get_value(gpiod_line* line) = 0;
  virtual int line_set_value(gpiod_line* line, int value) = 0;
  virtual int line_event_get_fd(gpiod_line* line) = 0;
  // Makes an event fd non-blocking (fcntl O_NONBLOCK): reads then fail with EAGAIN.
  virtual int set_nonblocking(int fd) = 0;
  virtual int line_event_read_fd(int fd, gpiod_line_event* event) = 0;
};

// The default: libgpiod and fcntl.
std::shared_ptr<GpiodApi> system_gpiod_api();

}  // namespace scooter::drivers::gpiod
