// The stereo camera as the loop sees it: start/stop, a non-blocking "newest pair if
// any", per-frame timestamps and sequence numbers, and statistics. Backends
// (DESIGN.md section 6): v4l2, shm:NAME, sim, replay:DIR.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>

namespace scooter::drivers {

// A left/right pair of 8-bit grey images. The caller owns the images and allocates them
// once (start-up); latest() copies into them without reallocating when sizes match.
struct StereoFrame {
  cv::Mat left;             // CV_8UC1
  cv::Mat right;            // CV_8UC1
  int64_t timestamp_ns = 0; // CLOCK_MONOTONIC (or simulation time) of the exposure
  uint64_t sequence = 0;    // pair sequence number, increasing by one per captured pair
};

struct CameraStats {
  uint64_t frames = 0;            // pairs delivered
  uint64_t dropped = 0;           // pairs captured but superseded before being taken
  uint64_t pairing_failures = 0;  // left/right frames that found no partner in tolerance
  uint64_t buffer_errors = 0;     // buffers flagged as errors or too short
  uint64_t reopens = 0;           // device reopened after loss
  uint64_t stalls = 0;            // dequeue watchdog expiries
};

enum class CameraState : uint8_t { kStopped, kStreaming, kStalled, kLost };

class StereoCamera {
 public:
  virtual ~StereoCamera() = default;

  // Start streaming; false with a message (device, what failed) in error on failure.
  virtual bool start(std::string* error) = 0;
  virtual void stop() = 0;
  // Copies the newest complete pair that arrived since the last call into out; never
  // blocks. False when no new pair is there.
  virtual bool latest(StereoFrame& out) = 0;
  virtual CameraState state() const = 0;
  virtual CameraStats stats() const = 0;
  virtual int width() const = 0;
  virtual int height() const = 0;
  // Called once per cycle: watchdog, reopen with backoff. Never blocks.
  virtual void service(int64_t now_ns) { (void)now_ns; }
};

}  // namespace scooter::drivers
