// The seam between the SocketCAN backend and the kernel: every system call the driver
// makes goes through here, so tests can put a fake CAN socket behind it. Each call
// returns its result or -errno (libcamera style); the caller adds the context.
#pragma once

#include <sys/socket.h>
#include <sys/types.h>
#include <time.h>

#include <cstddef>
#include <cstdint>

namespace scooter::drivers::socketcan {

class SocketCanSyscalls {
 public:
  virtual ~SocketCanSyscalls() = default;

  virtual int socket(int domain, int type, int protocol);
  virtual int ioctl(int fd, unsigned long request, void* arg);
  virtual int setsockopt(int fd, int level, int name, const void* value, socklen_t length);
  virtual int bind(int fd, const sockaddr* address, socklen_t length);
  virtual ssize_t recvmsg(int fd, msghdr* message, int flags);
  virtual ssize_t write(int fd, const void* buffer, size_t length);
  virtual int close(int fd);
  // clock_gettime in nanoseconds (CLOCK_MONOTONIC, CLOCK_REALTIME).
  virtual int64_t clock_ns(clockid_t clock);

  // The default: straight to the kernel.
  static SocketCanSyscalls& kernel();
};

}  // namespace scooter::drivers::socketcan
