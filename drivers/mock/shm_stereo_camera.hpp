// The "shm:NAME" camera backend: reads the newest stereo pair from the shared-memory ring
// that ShmFrameWriter fills, without locks. Torn slots are detected, counted and skipped; a
// restarted writer (new generation or a replaced object) makes it re-open; a ring with a bad
// header or another geometry than configured is refused with a message saying why.
#pragma once

#include <cstdint>
#include <string>

#include "drivers/mock/shm_frame_ring.hpp"
#include "drivers/mock/shm_object.hpp"
#include "drivers/stereo_camera.hpp"
#include "rt/log.hpp"

namespace scooter::drivers::mock {

struct ShmCameraOptions {
  std::string name;  // shm:NAME -> /dev/shm/scooter-frames-NAME
  int width = 640;   // what the ring must hold: anything else is refused
  int height = 480;
  int slots = 4;
  int64_t stall_timeout_ns = 1'000'000'000;       // no new frame this long: kStalled
  int64_t reopen_backoff_min_ns = 100'000'000;    // first retry after losing the ring
  int64_t reopen_backoff_max_ns = 2'000'000'000;  // backoff doubles up to this
};

class ShmStereoCamera final : public StereoCamera {
 public:
  // Throws std::invalid_argument for a bad name or geometry.
  explicit ShmStereoCamera(ShmCameraOptions options);

  // Opens the ring. A ring that is not there yet (writer not started) is not an error: the
  // camera is kLost and service() keeps trying. A bad header or another geometry is: false,
  // with the message in *error.
  bool start(std::string* error) override;
  void stop() override;
  bool latest(StereoFrame& out) override;
  CameraState state() const override { return state_; }
  CameraStats stats() const override { return stats_; }
  int width() const override { return geometry_.width; }
  int height() const override { return geometry_.height; }
  // Stall watchdog, and re-opening with backoff after the writer went or changed.
  void service(int64_t now_ns) override;

  uint64_t torn_slots() const { return torn_; }
  uint64_t generation() const { return generation_; }
  // Why the ring was last refused or lost (empty while streaming normally).
  const std::string& last_error() const { return last_error_; }

 private:
  enum class OpenResult { kOpened, kAbsent, kRefused };
  OpenResult open_ring(std::string* error);
  bool ring_replaced() const;
  bool read_slot(uint64_t index, StereoFrame& out);
  void lose(int64_t now_ns, const std::string& why);

  ShmCameraOptions options_;
  std::string object_;
  ShmRingGeometry geometry_;
  ShmMapping mapping_;
  CameraState state_ = CameraState::kStopped;
  CameraStats stats_;
  uint64_t generation_ = 0;
  bool taken_any_ = false;
  uint64_t last_index_ = 0;  // newest frame index delivered or skipped as torn (if taken_any_)
  uint64_t torn_ = 0;
  bool reopen_pending_ = false;
  bool opened_once_ = false;
  uint64_t seen_published_ = 0;
  int64_t last_progress_ns_ = -1;
  int64_t next_reopen_ns_ = 0;
  int64_t backoff_ns_ = 0;
  std::string last_error_;
  int64_t now_ns_ = 0;   // of the last service(), for rate-limited logs from latest()
  StereoFrame scratch_;  // a slot is copied here first, so a torn read never reaches out
  rt::RateLimiter torn_log_;
  rt::RateLimiter lost_log_;
};

}  // namespace scooter::drivers::mock
