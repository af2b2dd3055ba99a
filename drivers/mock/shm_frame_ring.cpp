// Geometry of the shm frame ring and the atomic word copies its seqlock relies on.
#include "drivers/mock/shm_frame_ring.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <stdexcept>

namespace scooter::drivers::mock {
namespace {

uint64_t* words(std::byte* plane) {
  return reinterpret_cast<uint64_t*>(plane);
}
uint64_t* words(const std::byte* plane) {
  // atomic_ref needs a non-const object; readers only ever load through it.
  return reinterpret_cast<uint64_t*>(const_cast<std::byte*>(plane));
}

uint64_t load(uint64_t* word) {
  return std::atomic_ref<uint64_t>(*word).load(std::memory_order_acquire);
}
void store(uint64_t* word, uint64_t value) {
  std::atomic_ref<uint64_t>(*word).store(value, std::memory_order_release);
}

}  // namespace

size_t ShmRingGeometry::plane_bytes() const {
  const size_t bytes = static_cast<size_t>(width) * static_cast<size_t>(height);
  return (bytes + 7) / 8 * 8;
}
size_t ShmRingGeometry::slot_bytes() const {
  const size_t bytes = sizeof(ShmSlotHeader) + 2 * plane_bytes();
  return (bytes + alignof(ShmSlotHeader) - 1) / alignof(ShmSlotHeader) * alignof(ShmSlotHeader);
}
size_t ShmRingGeometry::total_bytes() const {
  return sizeof(ShmRingHeader) + static_cast<size_t>(slots) * slot_bytes();
}
std::string ShmRingGeometry::to_string() const {
  return std::to_string(width) + "x" + std::to_string(height) + ", " + std::to_string(slots) +
         (slots == 1 ? " slot" : " slots");
}

void check_geometry(const ShmRingGeometry& g, const std::string& who) {
  if (g.width < 1 || g.width > kShmRingMaxSide || g.height < 1 || g.height > kShmRingMaxSide ||
      g.slots < 1 || g.slots > kShmRingMaxSlots) {
    throw std::invalid_argument(
        who + ": geometry " + g.to_string() + " is out of range: expected width and height 1-" +
        std::to_string(kShmRingMaxSide) + " and 1-" + std::to_string(kShmRingMaxSlots) + " slots");
  }
}

void copy_to_shared(std::byte* plane, size_t offset, const uint8_t* src, size_t n) {
  uint64_t* w = words(plane);
  while (n > 0 && offset % 8 != 0) {  // leading partial word: read, merge, write (one writer)
    uint64_t* word = w + offset / 8;
    const size_t at = offset % 8;
    const size_t take = std::min(n, 8 - at);
    uint64_t value = load(word);
    std::memcpy(reinterpret_cast<uint8_t*>(&value) + at, src, take);
    store(word, value);
    offset += take;
    src += take;
    n -= take;
  }
  uint64_t* word = w + offset / 8;
  for (; n >= 8; n -= 8, src += 8, ++word) {
    uint64_t value;
    std::memcpy(&value, src, 8);
    store(word, value);
  }
  if (n > 0) {
    uint64_t value = load(word);
    std::memcpy(&value, src, n);
    store(word, value);
  }
}

void copy_from_shared(uint8_t* dst, const std::byte* plane, size_t offset, size_t n) {
  uint64_t* w = words(plane);
  while (n > 0 && offset % 8 != 0) {
    const uint64_t value = load(w + offset / 8);
    const size_t at = offset % 8;
    const size_t take = std::min(n, 8 - at);
    std::memcpy(dst, reinterpret_cast<const uint8_t*>(&value) + at, take);
    offset += take;
    dst += take;
    n -= take;
  }
  uint64_t* word = w + offset / 8;
  for (; n >= 8; n -= 8, dst += 8, ++word) {
    const uint64_t value = load(word);
    std::memcpy(dst, &value, 8);
  }
  if (n > 0) {
    const uint64_t value = load(word);
    std::memcpy(dst, &value, n);
  }
}

}  // namespace scooter::drivers::mock
