// The seam between the V4L2 driver and the kernel: every system call the driver and
// scooter-cameras make goes through V4l2System, so tests can put a fake device behind it.
// Like libcamera's V4L2Device, each call returns -errno on failure and leaves the message
// to the caller, who knows the context.
#pragma once

#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <string>
#include <vector>

namespace scooter::drivers::v4l2 {

class V4l2System {
 public:
  virtual ~V4l2System() = default;

  // A file descriptor (>= 0) or -errno.
  virtual int open(const std::string& path, int flags) = 0;
  // 0 or -errno.
  virtual int close(int fd) = 0;
  // The ioctl's result (>= 0) or -errno. EINTR is returned, not retried: the caller decides.
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  // 0 and *addr set, or -errno.
  virtual int mmap(size_t length, int prot, int flags, int fd, off_t offset, void** addr) = 0;
  // 0 or -errno.
  virtual int munmap(void* addr, size_t length) = 0;
  // Number of ready descriptors or -errno.
  virtual int poll(pollfd* fds, nfds_t count, int timeout_ms) = 0;

  // For scooter-cameras: the entry names of a directory (empty when it does not exist)
  // and the target of a path with symbolic links resolved (empty when it does not resolve).
  virtual std::vector<std::string> list_directory(const std::string& path) = 0;
  virtual std::string resolve(const std::string& path) = 0;
};

// The default: the real kernel.
V4l2System& kernel_v4l2_system();

// ioctl with EINTR retried (bounded); EAGAIN is returned to the caller.
int xioctl(V4l2System& sys, int fd, unsigned long request, void* arg);

// "GREY", "YUYV", "MJPG", ... from a V4L2 fourcc; non-printable bytes become '?'.
std::string fourcc_to_string(uint32_t fourcc);

}  // namespace scooter::drivers::v4l2
