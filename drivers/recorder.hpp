// Recording what the loop sees (DESIGN.md section 11): decorators around the CAN bus and the
// stereo camera that pass every call through and hand a copy of each frame to a writer thread
// through preallocated lock-free queues, so the daemon is unchanged and never waits. A full
// queue drops the copy and counts it. The writer puts into DIR: can.log (candump -L lines,
// received R and sent T), frames/NNNNNN-left.png, -right.png and frames/index.csv, config.toml,
// and, last and atomically, manifest.json with the counts and a CRC-32 of every file
// (docs/recording-format.md).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/candump_log.hpp"
#include "drivers/stereo_camera.hpp"
#include "rt/spsc_queue.hpp"

namespace scooter::drivers {

inline constexpr const char* kRecordingFormat = "scooterd-recording";
inline constexpr int kRecordingVersion = 1;

struct RecorderOptions {
  std::string directory;               // created; must be absent or empty
  std::string can_interface = "can0";  // the interface name in can.log
  size_t can_queue_frames = 4096;      // CAN frames (both directions) waiting for the writer
  size_t frame_slots = 8;              // stereo pairs waiting for the writer
  int png_compression = 1;             // 0..9 (zlib level; 1 is fast)
  std::string config_toml;             // the effective configuration, written as config.toml
  // can.log time = the loop's time + this, so that its lines carry wall-clock time as candump
  // writes them (log2asc prints the date). Unset: CLOCK_REALTIME - CLOCK_MONOTONIC now, in
  // whole microseconds (the loop's clock is CLOCK_MONOTONIC in scooterd).
  std::optional<int64_t> log_time_offset_ns;
};

struct RecordingCounts {
  uint64_t can_rx = 0;          // received frames written to can.log
  uint64_t can_tx = 0;          // sent frames written to can.log
  uint64_t can_dropped = 0;     // frames the writer could not take (queue full)
  uint64_t frames_written = 0;  // stereo pairs written
  uint64_t frames_dropped = 0;  // pairs the writer could not take (all slots busy)
};

class Recorder;

// Passes everything through to the wrapped bus; read() and write() also queue each frame.
class RecordingCanBus final : public CanBus {
 public:
  size_t read(std::span<CanFrame> out) override;
  bool write(const CanFrame& frame) override;
  BusState state() const override { return bus_.state(); }
  CanStats stats() const override { return bus_.stats(); }
  void service(int64_t now_ns) override;

 private:
  friend class Recorder;
  RecordingCanBus(Recorder& recorder, CanBus& bus) : recorder_(recorder), bus_(bus) {}
  Recorder& recorder_;
  CanBus& bus_;
};

// Passes everything through; each pair latest() delivers is copied into a free slot.
class RecordingStereoCamera final : public StereoCamera {
 public:
  bool start(std::string* error) override { return camera_.start(error); }
  void stop() override { camera_.stop(); }
  bool latest(StereoFrame& out) override;
  CameraState state() const override { return camera_.state(); }
  CameraStats stats() const override { return camera_.stats(); }
  int width() const override { return camera_.width(); }
  int height() const override { return camera_.height(); }
  void service(int64_t now_ns) override;

 private:
  friend class Recorder;
  RecordingStereoCamera(Recorder& recorder, StereoCamera& camera)
      : recorder_(recorder), camera_(camera) {}
  Recorder& recorder_;
  StereoCamera& camera_;
};

class Recorder {
 public:
  // Creates DIR and DIR/frames and writes config.toml. Start-up only: throws
  // std::runtime_error naming the directory and what failed (exists and is not empty, cannot
  // be created, bad options).
  explicit Recorder(RecorderOptions options);
  // Finishes if finish() was not called (an error is then only logged).
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Start-up, before the loop runs: the decorators to give the daemon (one of each at most).
  // The camera's width() and height() size the frame slots.
  CanBus& record(CanBus& bus);
  StereoCamera& record(StereoCamera& camera);
  // Starts the writer thread (after record()). Until then frames are queued, not written.
  void start();

  // Stops taking frames, lets the writer write what it has, closes and syncs the files and
  // writes manifest.json. Throws std::runtime_error naming the file when writing failed (no
  // manifest is then written, so the recording is refused on replay). Idempotent.
  RecordingCounts finish();

  // Everything handed to the writer so far is on disk (lockstep simulation waits on it so
  // that a faster-than-real-time run drops nothing). Any thread.
  bool idle() const;
  // The loop's thread: the CAN queue has room for can_frames more and a frame slot is free
  // (or no camera is recorded), so the next cycle drops nothing. Lockstep waits on it, which
  // lets the writer work while the simulation runs.
  bool has_room(size_t can_frames) const;
  RecordingCounts counts() const;
  const std::string& directory() const { return options_.directory; }

 private:
  friend class RecordingCanBus;
  friend class RecordingStereoCamera;
  struct CanItem {
    CanFrame frame;
    CanDirection direction = CanDirection::kRx;
  };
  struct FrameSlot {
    cv::Mat left, right;
    int64_t timestamp_ns = 0;
    int64_t read_ns = 0;  // the loop's time (last service()) when it took the pair
    uint64_t sequence = 0;
  };
  struct FileEntry {
    std::string name;  // relative to the directory
    uint64_t bytes = 0;
    uint32_t crc = 0;
  };
  class StreamFile;

  // The loop's side.
  void note_time(int64_t now_ns);
  void push_can(const CanFrame& frame, CanDirection direction);
  void push_frame(const StereoFrame& frame);

  // The writer's side.
  void run_writer();
  bool write_pending();  // false when there was nothing
  void write_can(const CanItem& item);
  void write_frame(FrameSlot& slot);
  void fail(const std::string& what);

  RecorderOptions options_;
  std::unique_ptr<RecordingCanBus> can_;
  std::unique_ptr<RecordingStereoCamera> camera_;
  rt::SpscQueue<CanItem> can_queue_;
  std::vector<FrameSlot> slots_;
  std::unique_ptr<rt::SpscQueue<uint32_t>> free_slots_;    // writer -> loop
  std::unique_ptr<rt::SpscQueue<uint32_t>> filled_slots_;  // loop -> writer
  std::atomic<int64_t> start_ns_;
  std::atomic<int64_t> last_ns_;
  std::atomic<bool> taking_{true};
  std::atomic<bool> stop_writer_{false};
  std::atomic<uint64_t> can_pushed_{0}, can_done_{0}, can_dropped_{0};
  std::atomic<uint64_t> frames_pushed_{0}, frames_done_{0}, frames_dropped_{0};
  std::atomic<uint64_t> can_rx_{0}, can_tx_{0};
  // Writer thread only.
  std::unique_ptr<StreamFile> can_log_;
  std::unique_ptr<StreamFile> index_;
  std::vector<FileEntry> files_;
  std::vector<uint8_t> png_;
  std::string error_;
  uint64_t frame_number_ = 0;
  int width_ = 0, height_ = 0;
  int64_t log_offset_ns_ = 0;
  std::thread writer_;
  bool finished_ = false;
  RecordingCounts final_counts_;
};

}  // namespace scooter::drivers
