// POSIX shared-memory objects: open, create, map and name them (shm_open + mmap).
#include "drivers/mock/shm_object.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace scooter::drivers::mock {
namespace {

std::string errno_text(int err) {
  return std::strerror(err);
}

// Maps fd whole and closes it (the mapping keeps the object alive).
void* map_fd(int fd, size_t size, bool writable) {
  void* data =
      ::mmap(nullptr, size, writable ? PROT_READ | PROT_WRITE : PROT_READ, MAP_SHARED, fd, 0);
  return data == MAP_FAILED ? nullptr : data;
}

}  // namespace

std::string shm_object_name(std::string_view kind, std::string_view name) {
  bool ok = !name.empty() && name.size() <= 64;
  for (char c : name) {
    const bool allowed = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                         (c >= '0' && c <= '9') || c == '.' || c == '_' || c == '-';
    ok = ok && allowed;
  }
  if (!ok || name == "." || name == "..") {
    throw std::invalid_argument("shared memory name '" + std::string(name) + "' for " +
                                std::string(kind) +
                                ": expected 1-64 characters of A-Z a-z 0-9 . _ -");
  }
  return "/scooter-" + std::string(kind) + "-" + std::string(name);
}

ShmMapping::ShmMapping(std::string object, void* data, size_t size, ino_t inode)
    : object_(std::move(object)), data_(data), size_(size), inode_(inode) {}

ShmMapping::~ShmMapping() {
  if (data_ != nullptr) ::munmap(data_, size_);
}

ShmMapping::ShmMapping(ShmMapping&& other) noexcept
    : object_(std::move(other.object_)),
      data_(std::exchange(other.data_, nullptr)),
      size_(std::exchange(other.size_, 0)),
      inode_(std::exchange(other.inode_, 0)) {}

ShmMapping& ShmMapping::operator=(ShmMapping&& other) noexcept {
  if (this != &other) {
    if (data_ != nullptr) ::munmap(data_, size_);
    object_ = std::move(other.object_);
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
    inode_ = std::exchange(other.inode_, 0);
  }
  return *this;
}

ShmMapping ShmMapping::open_existing(const std::string& object, bool writable) {
  const int fd = ::shm_open(object.c_str(), writable ? O_RDWR : O_RDONLY, 0);
  if (fd < 0) return {};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    errno = err;
    return {};
  }
  if (st.st_size <= 0) {
    ::close(fd);
    errno = EAGAIN;
    return {};
  }
  const auto size = static_cast<size_t>(st.st_size);
  void* data = map_fd(fd, size, writable);
  const int err = errno;
  ::close(fd);
  if (data == nullptr) {
    errno = err;
    return {};
  }
  return ShmMapping(object, data, size, st.st_ino);
}

ShmMapping ShmMapping::create(const std::string& object, size_t size, mode_t mode) {
  const int fd = ::shm_open(object.c_str(), O_RDWR | O_CREAT | O_EXCL, mode);
  if (fd < 0) {
    throw std::runtime_error("shared memory " + object + ": cannot create: " + errno_text(errno));
  }
  ::fchmod(fd, mode);  // not narrowed by the umask: reader and writer may be other users
  struct stat st {};
  if (::ftruncate(fd, static_cast<off_t>(size)) != 0 || ::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    ::shm_unlink(object.c_str());
    throw std::runtime_error("shared memory " + object + ": cannot size to " +
                             std::to_string(size) + " bytes: " + errno_text(err));
  }
  void* data = map_fd(fd, size, true);
  const int err = errno;
  ::close(fd);
  if (data == nullptr) {
    ::shm_unlink(object.c_str());
    throw std::runtime_error("shared memory " + object + ": cannot map: " + errno_text(err));
  }
  return ShmMapping(object, data, size, st.st_ino);
}

ShmMapping ShmMapping::open_or_create(const std::string& object, size_t size, mode_t mode) {
  const int fd = ::shm_open(object.c_str(), O_RDWR | O_CREAT, mode);
  if (fd < 0) {
    throw std::runtime_error("shared memory " + object + ": cannot open: " + errno_text(errno));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    throw std::runtime_error("shared memory " + object + ": cannot stat: " + errno_text(err));
  }
  if (st.st_size == 0) {
    ::fchmod(fd, mode);
    if (::ftruncate(fd, static_cast<off_t>(size)) != 0) {
      const int err = errno;
      ::close(fd);
      throw std::runtime_error("shared memory " + object + ": cannot size to " +
                               std::to_string(size) + " bytes: " + errno_text(err));
    }
  } else if (static_cast<size_t>(st.st_size) != size) {
    ::close(fd);
    throw std::runtime_error("shared memory " + object + " has " + std::to_string(st.st_size) +
                             " bytes, expected " + std::to_string(size) +
                             " (made by another version? remove /dev/shm" + object + ")");
  }
  void* data = map_fd(fd, size, true);
  const int err = errno;
  ::close(fd);
  if (data == nullptr) {
    throw std::runtime_error("shared memory " + object + ": cannot map: " + errno_text(err));
  }
  return ShmMapping(object, data, size, st.st_ino);
}

ino_t ShmMapping::inode_of(const std::string& object) {
  const int fd = ::shm_open(object.c_str(), O_RDONLY, 0);
  if (fd < 0) return 0;
  struct stat st {};
  const bool ok = ::fstat(fd, &st) == 0;
  ::close(fd);
  return ok ? st.st_ino : 0;
}

bool ShmMapping::unlink(const std::string& object) {
  return ::shm_unlink(object.c_str()) == 0;
}

}  // namespace scooter::drivers::mock
