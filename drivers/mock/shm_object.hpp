// A POSIX shared-memory object mapped into this process, and the naming rule for the mock
// backends that cross processes: "shm:NAME" -> /dev/shm/scooter-frames-NAME,
// "mock:NAME" -> /dev/shm/scooter-gpio-NAME.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>
#include <string_view>

namespace scooter::drivers::mock {

// "/scooter-<kind>-<name>"; throws std::invalid_argument unless name is 1-64 characters of
// [A-Za-z0-9._-].
std::string shm_object_name(std::string_view kind, std::string_view name);

class ShmMapping {
 public:
  ShmMapping() = default;
  ~ShmMapping();
  ShmMapping(ShmMapping&& other) noexcept;
  ShmMapping& operator=(ShmMapping&& other) noexcept;
  ShmMapping(const ShmMapping&) = delete;
  ShmMapping& operator=(const ShmMapping&) = delete;

  // Maps an existing object whole; an empty mapping with errno set when it does not exist
  // (ENOENT) or cannot be opened or mapped. An object of size 0 maps as empty with EAGAIN.
  static ShmMapping open_existing(const std::string& object, bool writable);
  // Creates a new object of `size` bytes (zero-filled) with O_EXCL and the given mode;
  // throws std::runtime_error naming the object on failure (EEXIST: someone else made it).
  static ShmMapping create(const std::string& object, size_t size, mode_t mode);
  // Opens the object, creating it with `size` bytes when it is absent or empty; throws
  // std::runtime_error naming the object when it exists with another size.
  static ShmMapping open_or_create(const std::string& object, size_t size, mode_t mode);
  // Inode of the object now under that name, 0 when there is none.
  static ino_t inode_of(const std::string& object);
  // Removes the name; existing mappings stay valid. False (errno) when it was not there.
  static bool unlink(const std::string& object);

  explicit operator bool() const { return data_ != nullptr; }
  void* data() const { return data_; }
  size_t size() const { return size_; }
  ino_t inode() const { return inode_; }
  const std::string& object() const { return object_; }

 private:
  ShmMapping(std::string object, void* data, size_t size, ino_t inode);

  std::string object_;
  void* data_ = nullptr;
  size_t size_ = 0;
  ino_t inode_ = 0;
};

}  // namespace scooter::drivers::mock
