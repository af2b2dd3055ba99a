// One V4L2 capture device in mmap streaming mode (see v4l2_device.hpp).
#include "drivers/v4l2/v4l2_device.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "drivers/v4l2/v4l2_formats.hpp"

namespace scooter::drivers::v4l2 {
namespace {

// Bytes per pixel of the uncompressed formats we take; 0 for compressed ones.
uint32_t bytes_per_pixel(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY:
      return 1;
    case V4L2_PIX_FMT_YUYV:
      return 2;
    default:
      return 0;
  }
}

std::string size_text(uint32_t width, uint32_t height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

std::string error_text(int err) {
  return std::string(std::strerror(-err)) + " (errno " + std::to_string(-err) + ")";
}

}  // namespace

V4l2Device::V4l2Device(V4l2System& sys, std::string path) : sys_(sys), path_(std::move(path)) {}

V4l2Device::~V4l2Device() {
  close();
}

std::string V4l2Device::fail(std::string_view step, int err) const {
  std::string text = "camera " + path_;
  if (!card_.empty()) text += " (" + card_ + ")";
  text += ": ";
  text += step;
  if (err != 0) text += ": " + error_text(err);
  return text;
}

std::string V4l2Device::offer() const {
  return "; the device offers: " + describe_offer(enumerate_formats(sys_, fd_, false));
}

bool V4l2Device::open(std::string* error) {
  close();
  card_.clear();
  const int fd = sys_.open(path_, O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    *error = fail("cannot open", fd);
    return false;
  }
  fd_ = fd;
  v4l2_capability cap{};
  const int ret = xioctl(sys_, fd_, VIDIOC_QUERYCAP, &cap);
  if (ret < 0) {
    *error = fail("VIDIOC_QUERYCAP failed (is it a V4L2 device?)", ret);
    close();
    return false;
  }
  card_.assign(reinterpret_cast<const char*>(cap.card),
               strnlen(reinterpret_cast<const char*>(cap.card), sizeof(cap.card)));
  const uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
  if ((caps & V4L2_CAP_VIDEO_CAPTURE) == 0) {
    *error = fail((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0
                      ? "is a multi-planar capture device, expected single-planar VIDEO_CAPTURE"
                      : "is not a video capture device (no V4L2_CAP_VIDEO_CAPTURE; a metadata "
                        "node? pick the camera's other /dev/video)",
                  0);
    close();
    return false;
  }
  if ((caps & V4L2_CAP_STREAMING) == 0) {
    *error = fail("does not support streaming I/O (no V4L2_CAP_STREAMING)", 0);
    close();
    return false;
  }
  return true;
}

bool V4l2Device::set_format(uint32_t fourcc, uint32_t width, uint32_t height,
                            const std::vector<uint32_t>& accepted, std::string* error) {
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = width;
  fmt.fmt.pix.height = height;
  fmt.fmt.pix.pixelformat = fourcc;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  const std::string asked = fourcc_to_string(fourcc) + " " + size_text(width, height);
  const int ret = xioctl(sys_, fd_, VIDIOC_S_FMT, &fmt);
  if (ret < 0) {
    *error = fail("VIDIOC_S_FMT " + asked + " refused", ret) + offer();
    return false;
  }
  const v4l2_pix_format& pix = fmt.fmt.pix;
  const std::string set =
      fourcc_to_string(pix.pixelformat) + " " + size_text(pix.width, pix.height);
  if (std::find(accepted.begin(), accepted.end(), pix.pixelformat) == accepted.end()) {
    *error = fail("asked for " + asked + ", the driver set " + set +
                      ", which scooterd cannot read (GREY, YUYV or MJPG)",
                  0) +
             offer();
    return false;
  }
  if (pix.width != width || pix.height != height) {
    *error = fail("asked for " + asked + ", the driver set " + set +
                      " (the calibration is for the size asked)",
                  0) +
             offer();
    return false;
  }
  if (pix.field != V4L2_FIELD_NONE && pix.field != V4L2_FIELD_ANY) {
    *error = fail("the driver set interlaced field order " + std::to_string(pix.field) +
                      ", expected progressive frames (V4L2_FIELD_NONE)",
                  0);
    return false;
  }
  DeviceFormat format{pix.pixelformat, pix.width, pix.height, pix.bytesperline, pix.sizeimage};
  const uint32_t bpp = bytes_per_pixel(pix.pixelformat);
  if (bpp > 0) {
    const uint32_t min_stride = pix.width * bpp;
    if (format.bytes_per_line == 0) format.bytes_per_line = min_stride;
    if (format.bytes_per_line < min_stride) {
      *error =
          fail("the driver set " + std::to_string(format.bytes_per_line) + " bytes per line for " +
                   set + ", at least " + std::to_string(min_stride) + " expected",
               0);
      return false;
    }
    const uint32_t min_size = format.bytes_per_line * pix.height;
    if (format.size_image == 0) format.size_image = min_size;
    if (format.size_image < min_size) {
      *error =
          fail("the driver set an image size of " + std::to_string(format.size_image) +
                   " bytes for " + set + ", at least " + std::to_string(min_size) + " expected",
               0);
      return false;
    }
    if (format.bytes_per_line != min_stride) {
      spdlog::info("camera {}: rows padded to {} bytes (image {} bytes wide); adapting", path_,
                   format.bytes_per_line, min_stride);
    }
  } else {
    format.bytes_per_line = 0;
  }
  if (pix.pixelformat != fourcc) {
    spdlog::warn("camera {}: asked for {}, the driver set {}; converting from that instead", path_,
                 asked, set);
  }
  format_ = format;
  return true;
}

bool V4l2Device::set_frame_rate(double fps, std::string* error) {
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  int ret = xioctl(sys_, fd_, VIDIOC_G_PARM, &parm);
  if (ret < 0 || (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) == 0) {
    spdlog::warn("camera {}: no frame-rate control (VIDIOC_G_PARM {}); it keeps its own rate",
                 path_, ret < 0 ? error_text(ret) : std::string("without V4L2_CAP_TIMEPERFRAME"));
    frame_rate_ = 0.0;
    return true;
  }
  constexpr uint32_t kNumerator = 1000;
  parm.parm.capture.timeperframe.numerator = kNumerator;
  parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(std::lround(fps * kNumerator));
  ret = xioctl(sys_, fd_, VIDIOC_S_PARM, &parm);
  if (ret < 0) {
    *error = fail("VIDIOC_S_PARM " + std::to_string(fps) + " fps refused", ret);
    return false;
  }
  const auto& tpf = parm.parm.capture.timeperframe;
  frame_rate_ = tpf.numerator == 0 ? 0.0 : static_cast<double>(tpf.denominator) / tpf.numerator;
  if (std::abs(frame_rate_ - fps) > 0.01 * fps) {
    spdlog::warn("camera {}: asked for {:.3f} fps, the driver set {:.3f} fps", path_, fps,
                 frame_rate_);
  }
  return true;
}

bool V4l2Device::allocate_buffers(int count, int min_count, std::string* error) {
  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(count);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  int ret = xioctl(sys_, fd_, VIDIOC_REQBUFS, &req);
  if (ret < 0) {
    *error = fail("VIDIOC_REQBUFS " + std::to_string(count) + " mmap buffers refused", ret);
    return false;
  }
  buffers_requested_ = true;
  if (req.count < static_cast<uint32_t>(min_count)) {
    *error =
        fail("the driver granted " + std::to_string(req.count) + " of " + std::to_string(count) +
                 " buffers asked, at least " + std::to_string(min_count) + " are needed",
             0);
    close();
    return false;
  }
  if (req.count < static_cast<uint32_t>(count)) {
    spdlog::warn("camera {}: the driver granted {} of {} buffers asked; streaming with {}", path_,
                 req.count, count, req.count);
  }
  buffers_.assign(req.count, Mapping{});
  for (uint32_t index = 0; index < req.count; ++index) {
    v4l2_buffer buf{};
    buf.index = index;
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    ret = xioctl(sys_, fd_, VIDIOC_QUERYBUF, &buf);
    if (ret < 0) {
      *error = fail("VIDIOC_QUERYBUF " + std::to_string(index) + " failed", ret);
      close();
      return false;
    }
    if (format_.size_image > 0 && buf.length < format_.size_image) {
      *error =
          fail("buffer " + std::to_string(index) + " is " + std::to_string(buf.length) +
                   " bytes, smaller than the image (" + std::to_string(format_.size_image) + ")",
               0);
      close();
      return false;
    }
    void* data = nullptr;
    ret = sys_.mmap(buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                    static_cast<off_t>(buf.m.offset), &data);
    if (ret < 0) {
      *error = fail("mmap of buffer " + std::to_string(index) + " failed", ret);
      close();
      return false;
    }
    buffers_[index].data = data;
    buffers_[index].length = buf.length;
  }
  return true;
}

bool V4l2Device::stream_on(std::string* error) {
  for (uint32_t index = 0; index < buffers_.size(); ++index) {
    if (buffers_[index].queued) continue;
    const int ret = requeue(index);
    if (ret < 0) {
      *error = fail("VIDIOC_QBUF " + std::to_string(index) + " failed", ret);
      return false;
    }
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const int ret = xioctl(sys_, fd_, VIDIOC_STREAMON, &type);
  if (ret < 0) {
    *error = fail("VIDIOC_STREAMON failed", ret);
    return false;
  }
  streaming_ = true;
  return true;
}

DequeueResult V4l2Device::dequeue(CapturedBuffer* out, int* err) {
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  const int ret = xioctl(sys_, fd_, VIDIOC_DQBUF, &buf);
  if (ret == -EAGAIN) return DequeueResult::kEmpty;
  if (ret == -ENODEV) return DequeueResult::kLost;
  if (ret < 0) {
    *err = ret;
    return DequeueResult::kFailed;
  }
  if (buf.index >= buffers_.size()) {
    *err = -EINVAL;
    return DequeueResult::kFailed;
  }
  Mapping& mapping = buffers_[buf.index];
  mapping.queued = false;
  out->index = buf.index;
  out->data = static_cast<const uint8_t*>(mapping.data);
  out->bytes_used = std::min<uint32_t>(buf.bytesused, static_cast<uint32_t>(mapping.length));
  out->sequence = buf.sequence;
  out->timestamp_ns = static_cast<int64_t>(buf.timestamp.tv_sec) * 1'000'000'000 +
                      static_cast<int64_t>(buf.timestamp.tv_usec) * 1'000;
  out->error_flag = (buf.flags & V4L2_BUF_FLAG_ERROR) != 0;
  out->monotonic_clock =
      (buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  return DequeueResult::kBuffer;
}

int V4l2Device::requeue(uint32_t index) {
  if (index >= buffers_.size()) return -EINVAL;
  if (buffers_[index].queued) return -EBUSY;
  v4l2_buffer buf{};
  buf.index = index;
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  const int ret = xioctl(sys_, fd_, VIDIOC_QBUF, &buf);
  if (ret < 0) return ret;
  buffers_[index].queued = true;
  return 0;
}

void V4l2Device::close() {
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    (void)xioctl(sys_, fd_, VIDIOC_STREAMOFF, &type);  // ENODEV after an unplug is expected
    streaming_ = false;
  }
  bool mapped = false;
  for (auto& mapping : buffers_) {
    if (mapping.data != nullptr) {
      (void)sys_.munmap(mapping.data, mapping.length);
      mapped = true;
    }
  }
  if (buffers_requested_ || mapped) {
    v4l2_requestbuffers req{};
    req.count = 0;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    (void)xioctl(sys_, fd_, VIDIOC_REQBUFS, &req);
  }
  buffers_.clear();
  buffers_requested_ = false;
  (void)sys_.close(fd_);
  fd_ = -1;
}

}  // namespace scooter::drivers::v4l2
