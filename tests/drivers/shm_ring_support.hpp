// Helpers for the shm frame ring tests: unique ring names, frames whose every pixel is a
// function of their sequence number (so a torn or mixed frame is caught), and checks.
#pragma once

#include <unistd.h>

#include <atomic>
#include <opencv2/core.hpp>
#include <string>

#include "drivers/stereo_camera.hpp"

namespace scooter::drivers::testing {

inline std::string unique_ring_name(const char* what) {
  static std::atomic<int> counter{0};
  return std::string("test-") + what + "-" + std::to_string(::getpid()) + "-" +
         std::to_string(counter++);
}

inline uint8_t pattern_pixel(uint64_t sequence, int plane, int x, int y) {
  return static_cast<uint8_t>(sequence * 7 + static_cast<uint64_t>(plane) * 101 +
                              static_cast<uint64_t>(x) + 3 * static_cast<uint64_t>(y));
}

inline void fill_pattern(cv::Mat& image, uint64_t sequence, int plane) {
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x)
      image.at<uint8_t>(y, x) = pattern_pixel(sequence, plane, x, y);
  }
}

inline bool matches_pattern(const cv::Mat& image, uint64_t sequence, int plane) {
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      if (image.at<uint8_t>(y, x) != pattern_pixel(sequence, plane, x, y)) return false;
    }
  }
  return true;
}

// A frame is whole when both images carry the pattern of one sequence number and the
// timestamp the writer gave it (sequence * 1000 + 7).
inline bool frame_is_whole(const StereoFrame& frame, uint64_t sequence_of_pattern) {
  return matches_pattern(frame.left, sequence_of_pattern, 0) &&
         matches_pattern(frame.right, sequence_of_pattern, 1) &&
         frame.timestamp_ns == static_cast<int64_t>(sequence_of_pattern * 1000 + 7);
}

}  // namespace scooter::drivers::testing
