// The layout of the "shm:NAME" stereo frame ring (/dev/shm/scooter-frames-NAME), shared by
// ShmFrameWriter (the simulator in HIL runs) and ShmStereoCamera (the daemon): a header,
// then slot_count slots of {seqlock header, left plane, right plane}. One writer, any number
// of readers, no locks: each slot's sequence is odd while written and even when complete.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

namespace scooter::drivers::mock {

inline constexpr uint64_t kShmRingMagic = 0x314d5246434f4353ULL;  // "SCOCFRM1" little-endian
inline constexpr uint32_t kShmRingVersion = 1;
inline constexpr int kShmRingMaxSide = 8192;
inline constexpr int kShmRingMaxSlots = 64;

enum class ShmWriterState : uint32_t {
  kLive = 1,       // a writer is attached
  kClosed = 2,     // the writer closed cleanly; a new one may re-attach
  kAbandoned = 3,  // replaced by a new object under the same name: readers must re-open
};

struct ShmRingGeometry {
  int width = 0;
  int height = 0;
  int slots = 0;

  size_t plane_bytes() const;  // width * height rounded up to 8 (planes are 8-aligned)
  size_t slot_bytes() const;   // header and planes, rounded up to the header's alignment
  size_t total_bytes() const;
  std::string to_string() const;  // "640x480, 4 slots"
  bool operator==(const ShmRingGeometry&) const = default;
};

// Throws std::invalid_argument naming `who` unless 1 <= width, height <= 8192 and
// 1 <= slots <= 64.
void check_geometry(const ShmRingGeometry& geometry, const std::string& who);

// Geometry and version are written once, before magic is stored (release); they never
// change afterwards. Everything that changes is atomic.
struct alignas(64) ShmRingHeader {
  std::atomic<uint64_t> magic{0};
  uint32_t version = 0;
  uint32_t header_bytes = 0;
  uint32_t width = 0;
  uint32_t height = 0;
  uint32_t slot_count = 0;
  uint32_t slot_bytes = 0;
  uint64_t total_bytes = 0;
  uint64_t first_index = 0;  // the first frame index this object holds (earlier: other rings)
  std::atomic<uint64_t> generation{0};  // changes whenever a writer (re-)attaches
  std::atomic<uint64_t> published{0};   // frames completely written; frame k is in slot k % n
  std::atomic<uint32_t> writer_state{0};
  std::atomic<uint32_t> writer_pid{0};
};

struct alignas(64) ShmSlotHeader {
  std::atomic<uint64_t> seq{0};  // 2k + 1 while frame k is written, 2k + 2 once complete
  std::atomic<int64_t> timestamp_ns{0};
};

static_assert(std::atomic<uint64_t>::is_always_lock_free, "shared atomics must be lock-free");
static_assert(sizeof(ShmSlotHeader) % 8 == 0 && sizeof(ShmRingHeader) % 8 == 0);

inline ShmRingHeader* ring_header(void* base) {
  return static_cast<ShmRingHeader*>(base);
}
inline ShmSlotHeader* ring_slot(void* base, const ShmRingGeometry& g, uint64_t index) {
  return reinterpret_cast<ShmSlotHeader*>(static_cast<std::byte*>(base) + sizeof(ShmRingHeader) +
                                          (index % static_cast<uint64_t>(g.slots)) *
                                              g.slot_bytes());
}
// Plane 0 = left, 1 = right, of the slot's frame; 8-aligned.
inline std::byte* ring_plane(void* base, const ShmRingGeometry& g, uint64_t index, int plane) {
  return reinterpret_cast<std::byte*>(ring_slot(base, g, index)) + sizeof(ShmSlotHeader) +
         static_cast<size_t>(plane) * g.plane_bytes();
}

// Byte copies into and out of a shared plane made of 64-bit atomic accesses (release stores,
// acquire loads), so a reader racing the writer is a detected torn read rather than a data
// race. A seqlock without fences (Boehm, "Can seqlocks get along with programming language
// memory models?", MSPC 2012, discusses the variants): a reader that sees any word of a newer
// frame synchronizes with that frame's writer, so its second read of the slot's sequence
// sees the odd value or later and the copy is discarded. Plain moves on x86-64. `offset` is in
// bytes from the plane's start; the plane is 8-aligned.
void copy_to_shared(std::byte* plane, size_t offset, const uint8_t* src, size_t n);
void copy_from_shared(uint8_t* dst, const std::byte* plane, size_t offset, size_t n);

}  // namespace scooter::drivers::mock
