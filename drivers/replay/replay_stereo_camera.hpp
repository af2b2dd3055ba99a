// The `replay:DIR` camera backend: the stereo pairs of a recording, each due in the cycle
// whose time has reached the loop time at which the recorded loop took it (index.csv
// read_ns), delivered with its recorded time stamp and sequence; the time base is set at the
// first service(now) or ready(now) as for the CAN replay. PNG decoding never happens in
// latest(): a reader thread decodes ahead into a ring of preallocated slots, and ready(now)
// says whether the pair due by then is decoded (lockstep simulation waits on it).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "drivers/stereo_camera.hpp"

namespace scooter::drivers::replay {

class ReplayStereoCamera final : public StereoCamera {
 public:
  // Opens and checks the recording: manifest, index.csv (header, fields, increasing sequence
  // and times, the file names) and the size and CRC-32 of every frame file. Start-up only:
  // throws RecordingError naming the file and line.
  explicit ReplayStereoCamera(const std::string& directory, size_t ring_slots = 8);
  ~ReplayStereoCamera() override;

  bool start(std::string* error) override;  // starts the reader thread
  void stop() override;
  bool latest(StereoFrame& out) override;
  CameraState state() const override { return state_; }
  CameraStats stats() const override { return stats_; }
  int width() const override { return width_; }
  int height() const override { return height_; }
  void service(int64_t now_ns) override;

  // The pair due by now_ns (if any) is decoded, so latest() at now_ns will deliver it. Sets
  // the time base if it is not set yet. The loop's thread.
  bool ready(int64_t now_ns);
  // Every recorded pair has been delivered or passed over.
  bool finished() const { return next_ == entries_.size(); }
  size_t pairs() const { return entries_.size(); }

 private:
  struct Entry {
    uint64_t sequence = 0;
    int64_t timestamp_ns = 0;
    int64_t read_ns = 0;
    std::string left, right;  // paths
  };
  struct Slot {
    cv::Mat left, right;
    std::atomic<int64_t> entry{-1};  // the entry decoded into it; -1 none
    std::atomic<bool> failed{false};
  };

  void set_base(int64_t now_ns);
  int64_t due_entry(int64_t now_ns);  // the newest entry due by now_ns, -1 none
  void run_reader();

  std::vector<Entry> entries_;
  std::vector<Slot> slots_;
  int width_ = 0, height_ = 0;
  int64_t start_ns_ = 0;
  int64_t offset_ns_ = 0;
  int64_t now_ns_ = 0;
  bool based_ = false;
  size_t next_ = 0;                // the first entry not yet delivered or passed over (loop only)
  size_t cursor_ = 0;              // due_entry's scan position (loop only)
  std::atomic<size_t> wanted_{0};  // entries below this are not needed any more
  std::atomic<bool> stop_reader_{false};
  std::thread reader_;
  CameraState state_ = CameraState::kStopped;
  CameraStats stats_;
};

}  // namespace scooter::drivers::replay
