// A CAN bus and a stereo camera that keep real state for the recorder and replay tests: the
// bus hands out queued frames and keeps what was written; the camera delivers a pair of
// patterned images each time one is set.
#pragma once

#include <unistd.h>

#include <deque>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "drivers/can_bus.hpp"
#include "drivers/stereo_camera.hpp"

namespace scooter::drivers::test {

class FakeBus final : public CanBus {
 public:
  FakeBus() { pending_.resize(256); }
  // Queues a frame to be read (no allocation while fewer than 256 wait).
  void arrive(const CanFrame& f) { pending_[(head_ + count_++) % pending_.size()] = f; }
  size_t read(std::span<CanFrame> out) override {
    size_t n = 0;
    while (n < out.size() && count_ > 0) {
      out[n++] = pending_[head_];
      head_ = (head_ + 1) % pending_.size();
      --count_;
    }
    return n;
  }
  bool write(const CanFrame& f) override {
    ++written;
    last_written = f;
    return true;
  }
  BusState state() const override { return BusState::kOk; }
  CanStats stats() const override { return {}; }
  void service(int64_t now_ns) override { last_service_ns = now_ns; }

  uint64_t written = 0;
  CanFrame last_written;
  int64_t last_service_ns = -1;

 private:
  std::vector<CanFrame> pending_;
  size_t head_ = 0, count_ = 0;
};

class FakeCamera final : public StereoCamera {
 public:
  FakeCamera(int w, int h) : left_(h, w, CV_8UC1), right_(h, w, CV_8UC1) {}
  // The next pair: a pattern that depends on seed, so pairs differ.
  void capture(int64_t timestamp_ns, uint64_t seed) {
    for (int r = 0; r < left_.rows; ++r) {
      for (int c = 0; c < left_.cols; ++c) {
        left_.at<uint8_t>(r, c) = static_cast<uint8_t>(r * 7 + c * 3 + seed * 11);
        right_.at<uint8_t>(r, c) = static_cast<uint8_t>(r * 5 + c * 13 + seed * 17);
      }
    }
    timestamp_ns_ = timestamp_ns;
    ++sequence_;
    fresh_ = true;
  }
  bool start(std::string*) override { return true; }
  void stop() override {}
  bool latest(StereoFrame& out) override {
    if (!fresh_) return false;
    left_.copyTo(out.left);
    right_.copyTo(out.right);
    out.timestamp_ns = timestamp_ns_;
    out.sequence = sequence_;
    fresh_ = false;
    return true;
  }
  CameraState state() const override { return CameraState::kStreaming; }
  CameraStats stats() const override { return {}; }
  int width() const override { return left_.cols; }
  int height() const override { return left_.rows; }

  cv::Mat left_, right_;

 private:
  int64_t timestamp_ns_ = 0;
  uint64_t sequence_ = 0;
  bool fresh_ = false;
};

inline CanFrame frame(uint32_t id, int64_t t_ns, uint8_t first) {
  CanFrame f;
  f.id = id;
  f.dlc = 8;
  for (size_t i = 0; i < 8; ++i) f.data[i] = static_cast<uint8_t>(first + i);
  f.timestamp_ns = t_ns;
  return f;
}

// The test process's temporary directory, removed when the process ends.
inline const std::filesystem::path& temp_base() {
  struct Base {
    std::filesystem::path path =
        std::filesystem::temp_directory_path() / ("scooter-record-" + std::to_string(::getpid()));
    ~Base() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Base base;
  return base.path;
}

// A fresh directory path under the test's temporary directory (not created).
inline std::string fresh_dir(const std::string& name) {
  std::filesystem::create_directories(temp_base());
  const auto dir = temp_base() / name;
  std::filesystem::remove_all(dir);
  return dir.string();
}

}  // namespace scooter::drivers::test
