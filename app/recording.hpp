// Recording in scooterd (DESIGN.md section 11): the recorder's options from the configuration
// (the record.* keys, the effective config as config.toml), shared by scooterd and scooter-sim,
// and the switch that lets a recording start and stop while the loop runs (`--record DIR` at
// start-up, `record start DIR` / `record stop` over the control socket).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "config/config.hpp"
#include "drivers/can_bus.hpp"
#include "drivers/recorder.hpp"
#include "drivers/stereo_camera.hpp"

namespace scooter::app {

drivers::RecorderOptions recorder_options(const config::Config& config, std::string directory);

// A record request that could not be carried out; what() says what and why.
class RecordingError : public std::runtime_error {
 public:
  enum class Kind : uint8_t {
    kPath,     // the directory is not one a recording may have (outside the state directory)
    kRefused,  // already recording (start) or not recording (stop)
    kFailed,   // the directory could not be created or written, or finishing failed
  };
  RecordingError(Kind kind, const std::string& message)
      : std::runtime_error(message), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// The directory a `record start DIR` names: a relative DIR is taken in the state directory, an
// absolute one must lie in it ("." and ".." resolved lexically, as for map paths), and the
// state directory itself is refused. Throws RecordingError (kPath) saying what is expected.
std::string resolve_record_dir(std::string_view dir, const std::string& state_dir);

// Where a recording goes and what it has taken so far.
struct RecordingState {
  std::string directory;
  drivers::RecordingCounts counts;
};

// Sits between the loop and the bus (and camera) for the daemon's whole life. Idle it passes
// every call straight through; recording, it passes them through a drivers::Recorder's
// decorators, whose writer thread puts the traffic on disk. The loop's side is wait-free: one
// atomic pointer read and an in-flight count per call. start() and stop() are for one ordinary
// thread at a time (they lock against each other); stop() waits for the loop to leave the
// recorder's decorators before it finishes the recording, so the loop never waits.
class RecordingSwitch {
 public:
  // `camera` may be null (camera.uri = none). `base`: the recorder options without a
  // directory (recorder_options(config, "")).
  RecordingSwitch(drivers::CanBus& bus, drivers::StereoCamera* camera,
                  drivers::RecorderOptions base);
  // Finishes a recording still running (errors are logged).
  ~RecordingSwitch();
  RecordingSwitch(const RecordingSwitch&) = delete;
  RecordingSwitch& operator=(const RecordingSwitch&) = delete;

  // What to give the daemon instead of the bus and the camera (camera(): null without one).
  drivers::CanBus& bus() { return bus_; }
  drivers::StereoCamera* camera() { return camera_.get(); }

  // Creates `directory` (absent or empty), writes its config.toml and starts recording from
  // the loop's next call. Throws RecordingError: kRefused when already recording (nothing
  // changes), kFailed with the recorder's message (exists and is not empty, cannot be created).
  void start(const std::string& directory);
  // Stops taking frames, writes what was taken and the manifest. Throws RecordingError:
  // kRefused when not recording, kFailed when writing failed (the recording is then closed
  // without a manifest, and the switch is idle again).
  RecordingState stop();
  // nullopt when idle. Any thread.
  std::optional<RecordingState> state() const;
  bool recording() const;

 private:
  // Counts the loop's calls in flight through the recorder's decorators.
  class InFlight {
   public:
    explicit InFlight(std::atomic<uint32_t>& n) : n_(n) { n_.fetch_add(1); }
    ~InFlight() { n_.fetch_sub(1); }
    InFlight(const InFlight&) = delete;
    InFlight& operator=(const InFlight&) = delete;

   private:
    std::atomic<uint32_t>& n_;
  };

  class SwitchedBus final : public drivers::CanBus {
   public:
    SwitchedBus(RecordingSwitch& owner, drivers::CanBus& bus) : owner_(owner), bus_(bus) {}
    size_t read(std::span<drivers::CanFrame> out) override;
    bool write(const drivers::CanFrame& frame) override;
    drivers::BusState state() const override { return bus_.state(); }
    drivers::CanStats stats() const override { return bus_.stats(); }
    void service(int64_t now_ns) override;

   private:
    RecordingSwitch& owner_;
    drivers::CanBus& bus_;
  };

  class SwitchedCamera final : public drivers::StereoCamera {
   public:
    SwitchedCamera(RecordingSwitch& owner, drivers::StereoCamera& camera)
        : owner_(owner), camera_(camera) {}
    bool start(std::string* error) override { return camera_.start(error); }
    void stop() override { camera_.stop(); }
    bool latest(drivers::StereoFrame& out) override;
    drivers::CameraState state() const override { return camera_.state(); }
    drivers::CameraStats stats() const override { return camera_.stats(); }
    int width() const override { return camera_.width(); }
    int height() const override { return camera_.height(); }
    void service(int64_t now_ns) override;

   private:
    RecordingSwitch& owner_;
    drivers::StereoCamera& camera_;
  };

  drivers::CanBus& raw_bus_;
  drivers::StereoCamera* raw_camera_;  // null: no camera
  drivers::RecorderOptions base_;
  SwitchedBus bus_;
  std::unique_ptr<SwitchedCamera> camera_;
  // The loop's side: the recorder's decorators while recording, else null.
  std::atomic<drivers::CanBus*> recording_bus_{nullptr};
  std::atomic<drivers::StereoCamera*> recording_camera_{nullptr};
  std::atomic<uint32_t> in_flight_{0};
  // The control side.
  mutable std::mutex mutex_;
  std::unique_ptr<drivers::Recorder> recorder_;
};

}  // namespace scooter::app
