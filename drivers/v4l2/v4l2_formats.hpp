// What a V4L2 capture device offers: its pixel formats, frame sizes and frame intervals
// (VIDIOC_ENUM_FMT, VIDIOC_ENUM_FRAMESIZES, VIDIOC_ENUM_FRAMEINTERVALS). Used by the
// driver to say what a device offered when negotiation fails, and by scooter-cameras.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_system.hpp"

namespace scooter::drivers::v4l2 {

// A discrete interval (min == max) or a continuous / stepwise range, in seconds as a fraction.
struct FrameIntervalRange {
  uint32_t min_numerator = 0, min_denominator = 1;
  uint32_t max_numerator = 0, max_denominator = 1;
  bool discrete = true;
};

// A discrete size (min == max) or a stepwise range.
struct FrameSizeRange {
  uint32_t min_width = 0, max_width = 0, step_width = 1;
  uint32_t min_height = 0, max_height = 0, step_height = 1;
  bool discrete = true;
  std::vector<FrameIntervalRange> intervals;  // filled when asked for
};

struct FormatDescription {
  uint32_t fourcc = 0;
  std::string description;
  bool compressed = false;
  std::vector<FrameSizeRange> sizes;
};

// Enumerates the capture formats of an open device; the frame intervals only when
// with_intervals. Stops quietly at the first EINVAL (the end of each list, as V4L2 says).
std::vector<FormatDescription> enumerate_formats(V4l2System& sys, int fd, bool with_intervals);

// One line per format for error messages: "GREY 640x480 1280x720; YUYV 320x240-1920x1080".
std::string describe_offer(const std::vector<FormatDescription>& formats);

// "640x480", or "320x240 - 1920x1080 step 16x8" for a range.
std::string describe_size(const FrameSizeRange& size);
// "30.000 fps (1/30 s)", or "1.000 - 60.000 fps" for a range.
std::string describe_interval(const FrameIntervalRange& interval);

}  // namespace scooter::drivers::v4l2
