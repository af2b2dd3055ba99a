// The writing side of the "shm:NAME" frame ring: the simulator publishes each rendered
// stereo pair with its timestamp. A restarted writer re-attaches to a ring of the same
// geometry (and bumps its generation) or replaces one of another geometry.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>

#include "drivers/mock/shm_frame_ring.hpp"
#include "drivers/mock/shm_object.hpp"

namespace scooter::drivers::mock {

class ShmFrameWriter {
 public:
  // Opens /dev/shm/scooter-frames-NAME for writing: re-attaches when it holds a ring of this
  // geometry, otherwise (absent, other geometry, bad header) creates a new one, marking an
  // old valid ring abandoned so its readers re-open. Throws std::invalid_argument for a bad
  // name or geometry, std::runtime_error naming the object when shared memory fails.
  ShmFrameWriter(const std::string& name, const ShmRingGeometry& geometry, mode_t mode = 0660);
  // Marks the ring closed (readers see no more frames until a writer re-attaches); the
  // object stays so that readers survive a writer restart. remove() deletes it.
  ~ShmFrameWriter();
  ShmFrameWriter(const ShmFrameWriter&) = delete;
  ShmFrameWriter& operator=(const ShmFrameWriter&) = delete;

  // Publishes one pair (CV_8UC1, the ring's size; any stride). Throws std::invalid_argument
  // naming what was expected for another type or size. Never blocks; no allocation.
  void publish(const cv::Mat& left, const cv::Mat& right, int64_t timestamp_ns);

  const ShmRingGeometry& geometry() const { return geometry_; }
  const std::string& object() const { return mapping_.object(); }
  uint64_t published() const { return published_; }
  uint64_t generation() const { return generation_; }
  bool reattached() const { return reattached_; }

  // Deletes /dev/shm/scooter-frames-NAME (end of a HIL run, tests).
  static void remove(const std::string& name);

 private:
  void write_plane(uint64_t index, int plane, const cv::Mat& image);

  ShmRingGeometry geometry_;
  ShmMapping mapping_;
  uint64_t published_ = 0;
  uint64_t generation_ = 0;
  bool reattached_ = false;
};

}  // namespace scooter::drivers::mock
