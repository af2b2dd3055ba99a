// ShmFrameWriter: creates or re-attaches the ring, then publishes frames under the per-slot
// seqlock (odd while written, even when complete) and advances `published`.
#include "drivers/mock/shm_frame_writer.hpp"

#include <unistd.h>

#include <atomic>
#include <stdexcept>

namespace scooter::drivers::mock {
namespace {

bool header_valid(const ShmMapping& m) {
  if (m.size() < sizeof(ShmRingHeader)) return false;
  const ShmRingHeader* h = ring_header(m.data());
  return h->magic.load(std::memory_order_acquire) == kShmRingMagic &&
         h->version == kShmRingVersion && h->header_bytes == sizeof(ShmRingHeader) &&
         m.size() >= h->total_bytes;
}

bool same_geometry(const ShmRingHeader& h, const ShmRingGeometry& g) {
  return h.width == static_cast<uint32_t>(g.width) && h.height == static_cast<uint32_t>(g.height) &&
         h.slot_count == static_cast<uint32_t>(g.slots) && h.slot_bytes == g.slot_bytes() &&
         h.total_bytes == g.total_bytes();
}

}  // namespace

ShmFrameWriter::ShmFrameWriter(const std::string& name, const ShmRingGeometry& geometry,
                               mode_t mode)
    : geometry_(geometry) {
  const std::string object = shm_object_name("frames", name);
  check_geometry(geometry, "shm ring " + object);

  uint64_t carried_published = 0;
  uint64_t carried_generation = 0;
  ShmMapping old = ShmMapping::open_existing(object, true);
  if (old && header_valid(old) && same_geometry(*ring_header(old.data()), geometry) &&
      old.size() == geometry.total_bytes()) {
    mapping_ = std::move(old);
    reattached_ = true;
    ShmRingHeader* h = ring_header(mapping_.data());
    published_ = h->published.load(std::memory_order_acquire);
    generation_ = h->generation.fetch_add(1, std::memory_order_acq_rel) + 1;
    h->writer_pid.store(static_cast<uint32_t>(::getpid()), std::memory_order_relaxed);
    h->writer_state.store(static_cast<uint32_t>(ShmWriterState::kLive), std::memory_order_release);
    return;
  }
  if (old && header_valid(old)) {
    ShmRingHeader* h = ring_header(old.data());
    carried_published = h->published.load(std::memory_order_acquire);
    carried_generation = h->generation.fetch_add(1, std::memory_order_acq_rel) + 1;
    h->writer_state.store(static_cast<uint32_t>(ShmWriterState::kAbandoned),
                          std::memory_order_release);
  }
  if (old || errno != ENOENT) ShmMapping::unlink(object);  // other geometry, or not a ring
  old = ShmMapping();

  mapping_ = ShmMapping::create(object, geometry.total_bytes(), mode);
  ShmRingHeader* h = ring_header(mapping_.data());
  h->version = kShmRingVersion;
  h->header_bytes = sizeof(ShmRingHeader);
  h->width = static_cast<uint32_t>(geometry.width);
  h->height = static_cast<uint32_t>(geometry.height);
  h->slot_count = static_cast<uint32_t>(geometry.slots);
  h->slot_bytes = static_cast<uint32_t>(geometry.slot_bytes());
  h->total_bytes = geometry.total_bytes();
  h->first_index = carried_published;
  published_ = carried_published;  // pair sequence numbers keep increasing across writers
  generation_ = carried_generation + 1;
  for (int s = 0; s < geometry.slots; ++s) {
    // Slot s holds no frame yet: a sequence no frame index maps to.
    ring_slot(mapping_.data(), geometry, static_cast<uint64_t>(s))
        ->seq.store(0, std::memory_order_relaxed);
  }
  h->generation.store(generation_, std::memory_order_relaxed);
  h->published.store(published_, std::memory_order_relaxed);
  h->writer_pid.store(static_cast<uint32_t>(::getpid()), std::memory_order_relaxed);
  h->writer_state.store(static_cast<uint32_t>(ShmWriterState::kLive), std::memory_order_relaxed);
  h->magic.store(kShmRingMagic, std::memory_order_release);  // last: the ring is complete
}

ShmFrameWriter::~ShmFrameWriter() {
  if (!mapping_) return;
  ring_header(mapping_.data())
      ->writer_state.store(static_cast<uint32_t>(ShmWriterState::kClosed),
                           std::memory_order_release);
}

void ShmFrameWriter::remove(const std::string& name) {
  ShmMapping::unlink(shm_object_name("frames", name));
}

void ShmFrameWriter::write_plane(uint64_t index, int plane, const cv::Mat& image) {
  std::byte* dst = ring_plane(mapping_.data(), geometry_, index, plane);
  const auto w = static_cast<size_t>(geometry_.width);
  if (image.isContinuous()) {
    copy_to_shared(dst, 0, image.ptr<uint8_t>(0), w * static_cast<size_t>(geometry_.height));
    return;
  }
  for (int y = 0; y < geometry_.height; ++y) {
    copy_to_shared(dst, static_cast<size_t>(y) * w, image.ptr<uint8_t>(y), w);
  }
}

void ShmFrameWriter::publish(const cv::Mat& left, const cv::Mat& right, int64_t timestamp_ns) {
  for (const cv::Mat* image : {&left, &right}) {
    if (image->type() != CV_8UC1 || image->cols != geometry_.width ||
        image->rows != geometry_.height) {
      throw std::invalid_argument("shm ring " + mapping_.object() + ": cannot publish a " +
                                  std::string(image == &left ? "left" : "right") + " image of " +
                                  std::to_string(image->cols) + "x" + std::to_string(image->rows) +
                                  " type " + std::to_string(image->type()) + ": expected " +
                                  std::to_string(geometry_.width) + "x" +
                                  std::to_string(geometry_.height) + " CV_8UC1");
    }
  }
  const uint64_t k = published_;
  ShmSlotHeader* slot = ring_slot(mapping_.data(), geometry_, k);
  // Seqlock write: odd, the data with release stores (see copy_to_shared), even.
  slot->seq.store(2 * k + 1, std::memory_order_relaxed);
  slot->timestamp_ns.store(timestamp_ns, std::memory_order_release);
  write_plane(k, 0, left);
  write_plane(k, 1, right);
  slot->seq.store(2 * k + 2, std::memory_order_release);
  published_ = k + 1;
  ring_header(mapping_.data())->published.store(published_, std::memory_order_release);
}

}  // namespace scooter::drivers::mock
