// Recorder options from the configuration and the recording switch (see recording.hpp).
#include "app/recording.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <thread>

namespace scooter::app {
namespace {

namespace fs = std::filesystem;

// "a/b/.." -> "a"; "dir/" -> "dir".
fs::path normal(const fs::path& p) {
  fs::path out = p.lexically_normal();
  if (!out.empty() && !out.has_filename()) out = out.parent_path();
  return out;
}

}  // namespace

drivers::RecorderOptions recorder_options(const config::Config& config, std::string directory) {
  drivers::RecorderOptions o;
  o.directory = std::move(directory);
  o.can_interface = config.get_string("record.can_interface");
  o.can_queue_frames = static_cast<size_t>(config.get_int("record.can_queue_frames"));
  o.frame_slots = static_cast<size_t>(config.get_int("record.frame_slots"));
  o.png_compression = static_cast<int>(config.get_int("record.png_compression"));
  o.config_toml = config.to_toml();
  return o;
}

std::string resolve_record_dir(std::string_view dir, const std::string& state_dir) {
  using Kind = RecordingError::Kind;
  const fs::path base = normal(fs::absolute(fs::path(state_dir)));
  if (dir.empty()) {
    throw RecordingError(Kind::kPath,
                         "recording directory is empty: expected a directory name, e.g. run1");
  }
  const fs::path given(dir);
  const fs::path resolved = normal(given.is_absolute() ? given : base / given);
  const fs::path relative = resolved.lexically_relative(base);
  if (relative == ".") {
    throw RecordingError(Kind::kPath,
                         fmt::format("recording directory '{}' is the state directory {} "
                                     "itself: expected a new directory in it, e.g. run1",
                                     dir, base.string()));
  }
  if (relative.empty() || *relative.begin() == "..") {
    throw RecordingError(
        Kind::kPath,
        fmt::format("recording directory '{}' is outside the state directory {} "
                    "(paths.state_dir): expected a new directory in it, e.g. run1 or {}",
                    dir, base.string(), (base / "run1").string()));
  }
  return resolved.string();
}

// ---- the loop's side ----

size_t RecordingSwitch::SwitchedBus::read(std::span<drivers::CanFrame> out) {
  const InFlight guard(owner_.in_flight_);
  drivers::CanBus* recording = owner_.recording_bus_.load();
  return recording != nullptr ? recording->read(out) : bus_.read(out);
}

bool RecordingSwitch::SwitchedBus::write(const drivers::CanFrame& frame) {
  const InFlight guard(owner_.in_flight_);
  drivers::CanBus* recording = owner_.recording_bus_.load();
  return recording != nullptr ? recording->write(frame) : bus_.write(frame);
}

void RecordingSwitch::SwitchedBus::service(int64_t now_ns) {
  const InFlight guard(owner_.in_flight_);
  drivers::CanBus* recording = owner_.recording_bus_.load();
  if (recording != nullptr) {
    recording->service(now_ns);
  } else {
    bus_.service(now_ns);
  }
}

bool RecordingSwitch::SwitchedCamera::latest(drivers::StereoFrame& out) {
  const InFlight guard(owner_.in_flight_);
  drivers::StereoCamera* recording = owner_.recording_camera_.load();
  return recording != nullptr ? recording->latest(out) : camera_.latest(out);
}

void RecordingSwitch::SwitchedCamera::service(int64_t now_ns) {
  const InFlight guard(owner_.in_flight_);
  drivers::StereoCamera* recording = owner_.recording_camera_.load();
  if (recording != nullptr) {
    recording->service(now_ns);
  } else {
    camera_.service(now_ns);
  }
}

// ---- the control side ----

RecordingSwitch::RecordingSwitch(drivers::CanBus& bus, drivers::StereoCamera* camera,
                                 drivers::RecorderOptions base)
    : raw_bus_(bus), raw_camera_(camera), base_(std::move(base)), bus_(*this, bus) {
  if (camera != nullptr) camera_ = std::make_unique<SwitchedCamera>(*this, *camera);
}

RecordingSwitch::~RecordingSwitch() {
  if (!recording()) return;
  try {
    stop();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
  }
}

void RecordingSwitch::start(const std::string& directory) {
  std::lock_guard lock(mutex_);
  if (recorder_) {
    throw RecordingError(
        RecordingError::Kind::kRefused,
        fmt::format("already recording to {}: 'record stop' first", recorder_->directory()));
  }
  drivers::RecorderOptions options = base_;
  options.directory = directory;
  std::unique_ptr<drivers::Recorder> recorder;
  drivers::CanBus* bus = nullptr;
  drivers::StereoCamera* camera = nullptr;
  try {
    recorder = std::make_unique<drivers::Recorder>(std::move(options));
    bus = &recorder->record(raw_bus_);
    if (raw_camera_ != nullptr) camera = &recorder->record(*raw_camera_);
    recorder->start();
  } catch (const std::exception& e) {
    throw RecordingError(RecordingError::Kind::kFailed, e.what());
  }
  recorder_ = std::move(recorder);
  // The camera first: a pair taken before the bus is switched carries a time the recording
  // has already seen (the recorder's time starts at its first service()).
  recording_camera_.store(camera);
  recording_bus_.store(bus);
}

RecordingState RecordingSwitch::stop() {
  std::lock_guard lock(mutex_);
  if (!recorder_) {
    throw RecordingError(RecordingError::Kind::kRefused, "not recording: 'record start DIR' first");
  }
  recording_bus_.store(nullptr);
  recording_camera_.store(nullptr);
  // A call that read the old pointer is counted before it read it (sequentially consistent
  // atomics): once the count is zero, no call can still be in a decorator. The loop's calls
  // are short (no blocking), so this waits at most a call or two.
  while (in_flight_.load() != 0) std::this_thread::sleep_for(std::chrono::microseconds(100));
  std::unique_ptr<drivers::Recorder> recorder = std::move(recorder_);
  RecordingState state;
  state.directory = recorder->directory();
  try {
    state.counts = recorder->finish();
  } catch (const std::exception& e) {
    throw RecordingError(RecordingError::Kind::kFailed, e.what());
  }
  return state;
}

std::optional<RecordingState> RecordingSwitch::state() const {
  std::lock_guard lock(mutex_);
  if (!recorder_) return std::nullopt;
  return RecordingState{recorder_->directory(), recorder_->counts()};
}

bool RecordingSwitch::recording() const {
  std::lock_guard lock(mutex_);
  return recorder_ != nullptr;
}

}  // namespace scooter::app
