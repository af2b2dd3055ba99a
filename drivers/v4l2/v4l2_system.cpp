// The kernel behind the V4l2System seam: thin wrappers that return -errno.
#include "drivers/v4l2/v4l2_system.hpp"

#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <system_error>

namespace scooter::drivers::v4l2 {
namespace {

class KernelV4l2System final : public V4l2System {
 public:
  int open(const std::string& path, int flags) override {
    const int fd = ::open(path.c_str(), flags);  // NOLINT(cppcoreguidelines-pro-type-vararg)
    return fd < 0 ? -errno : fd;
  }
  int close(int fd) override { return ::close(fd) < 0 ? -errno : 0; }
  int ioctl(int fd, unsigned long request, void* arg) override {
    const int ret = ::ioctl(fd, request, arg);  // NOLINT(cppcoreguidelines-pro-type-vararg)
    return ret < 0 ? -errno : ret;
  }
  int mmap(size_t length, int prot, int flags, int fd, off_t offset, void** addr) override {
    void* mem = ::mmap(nullptr, length, prot, flags, fd, offset);
    if (mem == MAP_FAILED) return -errno;
    *addr = mem;
    return 0;
  }
  int munmap(void* addr, size_t length) override { return ::munmap(addr, length) < 0 ? -errno : 0; }
  int poll(pollfd* fds, nfds_t count, int timeout_ms) override {
    const int ret = ::poll(fds, count, timeout_ms);
    return ret < 0 ? -errno : ret;
  }
  std::vector<std::string> list_directory(const std::string& path) override {
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
      names.push_back(entry.path().filename().string());
    }
    return names;
  }
  std::string resolve(const std::string& path) override {
    std::error_code ec;
    auto target = std::filesystem::canonical(path, ec);
    return ec ? std::string() : target.string();
  }
};

}  // namespace

V4l2System& kernel_v4l2_system() {
  static KernelV4l2System system;
  return system;
}

int xioctl(V4l2System& sys, int fd, unsigned long request, void* arg) {
  constexpr int kMaxInterrupts = 16;
  int ret = 0;
  for (int attempt = 0; attempt < kMaxInterrupts; ++attempt) {
    ret = sys.ioctl(fd, request, arg);
    if (ret != -EINTR) return ret;
  }
  return ret;
}

std::string fourcc_to_string(uint32_t fourcc) {
  std::string text(4, '?');
  const uint32_t code = fourcc & ~(1U << 31);
  for (int i = 0; i < 4; ++i) {
    const auto c = static_cast<char>((code >> (8 * i)) & 0xffU);
    if (c >= 0x20 && c < 0x7f) text[static_cast<size_t>(i)] = c;
  }
  // Big-endian variants set the top bit (V4L2_PIX_FMT_FLAG_BE / 1U << 31).
  if ((fourcc & (1U << 31)) != 0) text += "-BE";
  return text;
}

}  // namespace scooter::drivers::v4l2
