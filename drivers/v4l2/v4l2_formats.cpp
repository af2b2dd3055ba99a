// Enumerating what a V4L2 device offers (see v4l2_formats.hpp).
#include "drivers/v4l2/v4l2_formats.hpp"

#include <linux/videodev2.h>

#include <cstdio>
#include <cstring>

namespace scooter::drivers::v4l2 {
namespace {

std::vector<FrameIntervalRange> enumerate_intervals(V4l2System& sys, int fd, uint32_t fourcc,
                                                    uint32_t width, uint32_t height) {
  std::vector<FrameIntervalRange> intervals;
  for (uint32_t index = 0;; ++index) {
    v4l2_frmivalenum ival{};
    ival.index = index;
    ival.pixel_format = fourcc;
    ival.width = width;
    ival.height = height;
    if (xioctl(sys, fd, VIDIOC_ENUM_FRAMEINTERVALS, &ival) < 0) break;
    FrameIntervalRange range;
    if (ival.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
      range.min_numerator = range.max_numerator = ival.discrete.numerator;
      range.min_denominator = range.max_denominator = ival.discrete.denominator;
      intervals.push_back(range);
    } else {
      range.discrete = false;
      range.min_numerator = ival.stepwise.min.numerator;
      range.min_denominator = ival.stepwise.min.denominator;
      range.max_numerator = ival.stepwise.max.numerator;
      range.max_denominator = ival.stepwise.max.denominator;
      intervals.push_back(range);
      break;  // a stepwise range is the only entry
    }
  }
  return intervals;
}

double fps_of(uint32_t numerator, uint32_t denominator) {
  return numerator == 0 ? 0.0 : static_cast<double>(denominator) / numerator;
}

}  // namespace

std::vector<FormatDescription> enumerate_formats(V4l2System& sys, int fd, bool with_intervals) {
  std::vector<FormatDescription> formats;
  for (uint32_t index = 0;; ++index) {
    v4l2_fmtdesc desc{};
    desc.index = index;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(sys, fd, VIDIOC_ENUM_FMT, &desc) < 0) break;
    FormatDescription format;
    format.fourcc = desc.pixelformat;
    format.description.assign(
        reinterpret_cast<const char*>(desc.description),
        strnlen(reinterpret_cast<const char*>(desc.description), sizeof(desc.description)));
    format.compressed = (desc.flags & V4L2_FMT_FLAG_COMPRESSED) != 0;
    for (uint32_t size_index = 0;; ++size_index) {
      v4l2_frmsizeenum size{};
      size.index = size_index;
      size.pixel_format = desc.pixelformat;
      if (xioctl(sys, fd, VIDIOC_ENUM_FRAMESIZES, &size) < 0) break;
      FrameSizeRange range;
      if (size.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        range.min_width = range.max_width = size.discrete.width;
        range.min_height = range.max_height = size.discrete.height;
      } else {
        range.discrete = false;
        range.min_width = size.stepwise.min_width;
        range.max_width = size.stepwise.max_width;
        range.step_width = size.stepwise.step_width;
        range.min_height = size.stepwise.min_height;
        range.max_height = size.stepwise.max_height;
        range.step_height = size.stepwise.step_height;
      }
      if (with_intervals) {
        // For a range, the intervals at its largest size are the informative ones.
        range.intervals =
            enumerate_intervals(sys, fd, desc.pixelformat, range.max_width, range.max_height);
      }
      format.sizes.push_back(std::move(range));
      if (size.type != V4L2_FRMSIZE_TYPE_DISCRETE) break;
    }
    formats.push_back(std::move(format));
  }
  return formats;
}

std::string describe_size(const FrameSizeRange& size) {
  char text[96];
  if (size.discrete) {
    std::snprintf(text, sizeof(text), "%ux%u", size.min_width, size.min_height);
  } else {
    std::snprintf(text, sizeof(text), "%ux%u - %ux%u step %ux%u", size.min_width, size.min_height,
                  size.max_width, size.max_height, size.step_width, size.step_height);
  }
  return text;
}

std::string describe_interval(const FrameIntervalRange& interval) {
  char text[96];
  if (interval.discrete) {
    std::snprintf(text, sizeof(text), "%.3f fps (%u/%u s)",
                  fps_of(interval.min_numerator, interval.min_denominator), interval.min_numerator,
                  interval.min_denominator);
  } else {
    std::snprintf(text, sizeof(text), "%.3f - %.3f fps",
                  fps_of(interval.max_numerator, interval.max_denominator),
                  fps_of(interval.min_numerator, interval.min_denominator));
  }
  return text;
}

std::string describe_offer(const std::vector<FormatDescription>& formats) {
  if (formats.empty()) return "no capture formats";
  std::string text;
  for (const auto& format : formats) {
    if (!text.empty()) text += "; ";
    text += fourcc_to_string(format.fourcc);
    for (const auto& size : format.sizes) text += " " + describe_size(size);
  }
  return text;
}

}  // namespace scooter::drivers::v4l2
