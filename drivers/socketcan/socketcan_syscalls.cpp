// The kernel side of the SocketCAN seam: each call made directly, errno returned negated.
#include "drivers/socketcan/socketcan_syscalls.hpp"

#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>

namespace scooter::drivers::socketcan {
namespace {

template <typename T>
T result(T value) {
  return value < 0 ? static_cast<T>(-errno) : value;
}

}  // namespace

int SocketCanSyscalls::socket(int domain, int type, int protocol) {
  return result(::socket(domain, type, protocol));
}

int SocketCanSyscalls::ioctl(int fd, unsigned long request, void* arg) {
  return result(::ioctl(fd, request, arg));
}

int SocketCanSyscalls::setsockopt(int fd, int level, int name, const void* value,
                                  socklen_t length) {
  return result(::setsockopt(fd, level, name, value, length));
}

int SocketCanSyscalls::bind(int fd, const sockaddr* address, socklen_t length) {
  return result(::bind(fd, address, length));
}

ssize_t SocketCanSyscalls::recvmsg(int fd, msghdr* message, int flags) {
  return result(::recvmsg(fd, message, flags));
}

ssize_t SocketCanSyscalls::write(int fd, const void* buffer, size_t length) {
  return result(::write(fd, buffer, length));
}

int SocketCanSyscalls::close(int fd) {
  return result(::close(fd));
}

int64_t SocketCanSyscalls::clock_ns(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

SocketCanSyscalls& SocketCanSyscalls::kernel() {
  static SocketCanSyscalls instance;
  return instance;
}

}  // namespace scooter::drivers::socketcan
