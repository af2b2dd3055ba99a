// The fake V4L2 device and system (see v4l2_fake_device.hpp).
#include "tests/drivers/v4l2_fake_device.hpp"

#include <fcntl.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace scooter::drivers::v4l2::fake {
namespace {

constexpr uint32_t kOffsetStride = 1U << 20;  // mmap cookie of buffer i: i * stride

void copy_text(uint8_t* dst, size_t size, const std::string& text) {
  std::memset(dst, 0, size);
  std::memcpy(dst, text.data(), std::min(size - 1, text.size()));
}

uint32_t bytes_per_pixel(uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_GREY ? 1 : fourcc == V4L2_PIX_FMT_YUYV ? 2 : 0;
}

}  // namespace

uint8_t exact_pattern(uint32_t x, uint32_t y, uint32_t sequence) {
  return static_cast<uint8_t>((x * 7 + y * 13 + sequence * 29) & 0xFFU);
}

uint8_t smooth_pattern(uint32_t x, uint32_t y, uint32_t sequence, uint32_t width, uint32_t height) {
  return static_cast<uint8_t>(40 + (x + y) * 120 / (width + height) + 10 * (sequence % 8));
}

FakeV4l2Device::FakeV4l2Device(std::vector<FakeFormat> formats_in, std::string card_in,
                               std::string bus_info_in)
    : formats(std::move(formats_in)), card(std::move(card_in)), bus_info(std::move(bus_info_in)) {
  reset_state();
}

void FakeV4l2Device::reset_state() {
  streaming_ = false;
  buffers_.clear();
  queued_.clear();
  done_.clear();
  sequence_ = 0;
  if (!formats.empty() && !formats.front().sizes.empty()) {
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.pixelformat = formats.front().fourcc;
    fmt.fmt.pix.width = formats.front().sizes.front().first;
    fmt.fmt.pix.height = formats.front().sizes.front().second;
    set_format(&fmt, true);
  }
  fps_ = formats.empty() || formats.front().fps.empty() ? 30 : formats.front().fps.front();
}

const FakeFormat* FakeV4l2Device::find(uint32_t fourcc) const {
  for (const auto& format : formats) {
    if (format.fourcc == fourcc) return &format;
  }
  return nullptr;
}

size_t FakeV4l2Device::count(BufferState state) const {
  return static_cast<size_t>(std::count_if(buffers_.begin(), buffers_.end(),
                                           [&](const Buffer& b) { return b.state == state; }));
}

// Like a real driver: an unsupported format becomes a supported one, the size becomes the
// nearest supported size; then the stride and image size follow.
int FakeV4l2Device::set_format(v4l2_format* fmt, bool apply) {
  if (fmt->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
  v4l2_pix_format& pix = fmt->fmt.pix;
  uint32_t fourcc = substitute_fourcc.value_or(pix.pixelformat);
  const FakeFormat* format = find(fourcc);
  if (format == nullptr) format = &formats.front();
  fourcc = format->fourcc;
  auto best = format->sizes.front();
  int64_t best_distance = INT64_MAX;
  for (const auto& size : format->sizes) {
    const int64_t distance =
        std::abs(int64_t{size.first} - pix.width) + std::abs(int64_t{size.second} - pix.height);
    if (distance < best_distance) {
      best_distance = distance;
      best = size;
    }
  }
  pix.pixelformat = fourcc;
  pix.width = best.first;
  pix.height = best.second;
  pix.field = V4L2_FIELD_NONE;
  const uint32_t bpp = bytes_per_pixel(fourcc);
  pix.bytesperline = bpp == 0 ? 0 : best.first * bpp + stride_padding;
  pix.sizeimage = bpp == 0 ? best.first * best.second : pix.bytesperline * best.second;
  pix.colorspace = V4L2_COLORSPACE_SRGB;
  if (apply) {
    fourcc_ = pix.pixelformat;
    width_ = pix.width;
    height_ = pix.height;
    bytes_per_line_ = pix.bytesperline;
    size_image_ = pix.sizeimage;
  }
  return 0;
}

void FakeV4l2Device::fill(Buffer& buffer) {
  auto& memory = *buffer.memory;
  buffer.bytes_used = size_image_;
  if (fourcc_ == V4L2_PIX_FMT_MJPEG) {
    cv::Mat image(static_cast<int>(height_), static_cast<int>(width_), CV_8UC1);
    for (uint32_t y = 0; y < height_; ++y) {
      for (uint32_t x = 0; x < width_; ++x) {
        image.at<uint8_t>(static_cast<int>(y), static_cast<int>(x)) =
            smooth_pattern(x, y, sequence_, width_, height_);
      }
    }
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});
    const size_t n = std::min(jpeg.size(), memory.size());
    std::memcpy(memory.data(), jpeg.data(), n);
    buffer.bytes_used = static_cast<uint32_t>(n);
    return;
  }
  std::fill(memory.begin(), memory.end(), kPaddingByte);
  for (uint32_t y = 0; y < height_; ++y) {
    uint8_t* row = memory.data() + static_cast<size_t>(y) * bytes_per_line_;
    for (uint32_t x = 0; x < width_; ++x) {
      const uint8_t luma = exact_pattern(x, y, sequence_);
      if (fourcc_ == V4L2_PIX_FMT_GREY) {
        row[x] = luma;
      } else {
        row[2 * x] = luma;
        row[2 * x + 1] = (x % 2 == 0) ? kChromaU : kChromaV;
      }
    }
  }
}

bool FakeV4l2Device::produce(int64_t timestamp_ns) {
  const uint32_t sequence = sequence_;
  if (!plugged_ || !streaming_ || queued_.empty()) {
    ++sequence_;
    ++frames_lost_;
    return false;
  }
  Buffer& buffer = buffers_[queued_.front()];
  fill(buffer);
  buffer.sequence = sequence;
  buffer.timestamp.tv_sec = timestamp_ns / 1'000'000'000;
  buffer.timestamp.tv_usec = (timestamp_ns % 1'000'000'000) / 1'000;
  buffer.flags = V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_DONE | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  if (next_frame_error) buffer.flags |= V4L2_BUF_FLAG_ERROR;
  if (next_frame_bytes) buffer.bytes_used = std::min(buffer.bytes_used, *next_frame_bytes);
  if (next_frame_payload) {
    const auto& payload = *next_frame_payload;
    std::memcpy(buffer.memory->data(), payload.data(),
                std::min(payload.size(), buffer.memory->size()));
    buffer.bytes_used = static_cast<uint32_t>(std::min(payload.size(), buffer.memory->size()));
  }
  next_frame_error = false;
  next_frame_bytes.reset();
  next_frame_payload.reset();
  buffer.state = BufferState::kDone;
  done_.push_back(queued_.front());
  queued_.pop_front();
  ++sequence_;
  return true;
}

void FakeV4l2Device::unplug() {
  plugged_ = false;
}

void FakeV4l2Device::replug() {
  plugged_ = true;
  ++generation_;
  mapped_ = 0;  // old mappings belong to the old instance
  reset_state();
}

int FakeV4l2Device::handle(unsigned long request, void* arg, bool nonblocking) {
  if (!plugged_) return -ENODEV;
  auto injected_errors = injected.find(request);
  if (injected_errors != injected.end() && !injected_errors->second.empty()) {
    const int err = injected_errors->second.front();
    injected_errors->second.pop_front();
    return -err;
  }
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      *cap = v4l2_capability{};
      copy_text(cap->driver, sizeof(cap->driver), "fakecam");
      copy_text(cap->card, sizeof(cap->card), card);
      copy_text(cap->bus_info, sizeof(cap->bus_info), bus_info);
      cap->version = 0x060100;
      cap->device_caps = capabilities;
      cap->capabilities = capabilities | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc->index >= formats.size()) {
        return -EINVAL;
      }
      const uint32_t fourcc = formats[desc->index].fourcc;
      desc->pixelformat = fourcc;
      desc->flags = fourcc == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      copy_text(desc->description, sizeof(desc->description),
                fourcc == V4L2_PIX_FMT_GREY    ? "8-bit Greyscale"
                : fourcc == V4L2_PIX_FMT_YUYV  ? "YUYV 4:2:2"
                : fourcc == V4L2_PIX_FMT_MJPEG ? "Motion-JPEG"
                                               : "Other");
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* size = static_cast<v4l2_frmsizeenum*>(arg);
      const FakeFormat* format = find(size->pixel_format);
      if (format == nullptr || size->index >= format->sizes.size()) return -EINVAL;
      size->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      size->discrete.width = format->sizes[size->index].first;
      size->discrete.height = format->sizes[size->index].second;
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* ival = static_cast<v4l2_frmivalenum*>(arg);
      const FakeFormat* format = find(ival->pixel_format);
      if (format == nullptr || ival->index >= format->fps.size()) return -EINVAL;
      const bool size_ok = std::any_of(
          format->sizes.begin(), format->sizes.end(),
          [&](const auto& s) { return s.first == ival->width && s.second == ival->height; });
      if (!size_ok) return -EINVAL;
      ival->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      ival->discrete.numerator = 1;
      ival->discrete.denominator = format->fps[ival->index];
      return 0;
    }
    case VIDIOC_G_FMT: {
      auto* fmt = static_cast<v4l2_format*>(arg);
      if (fmt->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      fmt->fmt.pix = v4l2_pix_format{};
      fmt->fmt.pix.pixelformat = fourcc_;
      fmt->fmt.pix.width = width_;
      fmt->fmt.pix.height = height_;
      fmt->fmt.pix.bytesperline = bytes_per_line_;
      fmt->fmt.pix.sizeimage = size_image_;
      fmt->fmt.pix.field = V4L2_FIELD_NONE;
      return 0;
    }
    case VIDIOC_S_FMT: {
      if (!buffers_.empty()) return -EBUSY;  // the queue is in use
      if (refuse_format) return -EINVAL;
      return set_format(static_cast<v4l2_format*>(arg), true);
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      if (!frame_rate_control) return -ENOTTY;
      auto* parm = static_cast<v4l2_streamparm*>(arg);
      if (parm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      if (request == VIDIOC_S_PARM) {
        const auto& tpf = parm->parm.capture.timeperframe;
        const double asked = tpf.numerator == 0 ? 30.0 : 1.0 * tpf.denominator / tpf.numerator;
        const FakeFormat* format = find(fourcc_);
        uint32_t best = fps_;
        double best_distance = 1e9;
        for (uint32_t fps : format->fps) {
          if (std::abs(fps - asked) < best_distance) {
            best_distance = std::abs(fps - asked);
            best = fps;
          }
        }
        fps_ = best;
      }
      parm->parm.capture = v4l2_captureparm{};
      parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm->parm.capture.timeperframe.numerator = 1;
      parm->parm.capture.timeperframe.denominator = fps_;
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* req = static_cast<v4l2_requestbuffers*>(arg);
      if (req->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || req->memory != V4L2_MEMORY_MMAP) {
        return -EINVAL;
      }
      if (streaming_) return -EBUSY;
      if (mapped_ > 0) return -EBUSY;  // buffers still mapped: the kernel refuses to free them
      buffers_.clear();
      queued_.clear();
      done_.clear();
      req->count = std::min(req->count, max_buffers);
      for (uint32_t i = 0; i < req->count; ++i) {
        Buffer buffer;
        buffer.memory = std::make_shared<std::vector<uint8_t>>(size_image_, 0);
        buffers_.push_back(std::move(buffer));
      }
      req->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* buf = static_cast<v4l2_buffer*>(arg);
      if (buf->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buf->index >= buffers_.size()) {
        return -EINVAL;
      }
      buf->length = static_cast<uint32_t>(buffers_[buf->index].memory->size());
      buf->m.offset = buf->index * kOffsetStride;
      buf->flags = buffers_[buf->index].state == BufferState::kQueued ? V4L2_BUF_FLAG_QUEUED : 0;
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* buf = static_cast<v4l2_buffer*>(arg);
      if (buf->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buf->memory != V4L2_MEMORY_MMAP ||
          buf->index >= buffers_.size() || buffers_[buf->index].state != BufferState::kDequeued) {
        return -EINVAL;
      }
      buffers_[buf->index].state = BufferState::kQueued;
      queued_.push_back(buf->index);
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* buf = static_cast<v4l2_buffer*>(arg);
      if (buf->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || !streaming_) return -EINVAL;
      if (done_.empty()) return nonblocking ? -EAGAIN : -EDEADLK;
      const uint32_t index = done_.front();
      done_.pop_front();
      Buffer& buffer = buffers_[index];
      buffer.state = BufferState::kDequeued;
      buf->index = index;
      buf->bytesused = buffer.bytes_used;
      buf->flags = buffer.flags;
      buf->sequence = buffer.sequence;
      buf->timestamp = buffer.timestamp;
      buf->field = V4L2_FIELD_NONE;
      buf->length = static_cast<uint32_t>(buffer.memory->size());
      buf->m.offset = index * kOffsetStride;
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffers_.empty()) {
        return -EINVAL;
      }
      streaming_ = true;
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      streaming_ = false;
      for (auto& buffer : buffers_) buffer.state = BufferState::kDequeued;
      queued_.clear();
      done_.clear();
      return 0;
    }
    default:
      return -ENOTTY;
  }
}

void FakeV4l2System::add_device(const std::string& path, FakeV4l2Device* device) {
  devices_[path] = device;
}

void FakeV4l2System::add_link(const std::string& link, const std::string& target) {
  links_[link] = target;
}

FakeV4l2System::OpenFile* FakeV4l2System::file(int fd) {
  auto it = fds_.find(fd);
  return it == fds_.end() ? nullptr : &it->second;
}

int FakeV4l2System::open(const std::string& path, int flags) {
  auto it = devices_.find(resolve(path));
  if (it == devices_.end() || !it->second->plugged_) return -ENOENT;
  if ((flags & O_NONBLOCK) == 0) ++blocking_calls_;
  const int fd = next_fd_++;
  fds_[fd] = OpenFile{it->second, it->second->generation_, (flags & O_NONBLOCK) != 0};
  return fd;
}

int FakeV4l2System::close(int fd) {
  OpenFile* open_file = file(fd);
  if (open_file == nullptr) return -EBADF;
  FakeV4l2Device& device = *open_file->device;
  if (open_file->generation == device.generation_ && device.plugged_) {
    // Closing the file that owns the queue stops streaming and frees unmapped buffers.
    device.streaming_ = false;
    device.queued_.clear();
    device.done_.clear();
    if (device.mapped_ == 0) device.buffers_.clear();
  }
  fds_.erase(fd);
  return 0;
}

int FakeV4l2System::ioctl(int fd, unsigned long request, void* arg) {
  ++calls_[request];
  OpenFile* open_file = file(fd);
  if (open_file == nullptr) return -EBADF;
  if (open_file->generation != open_file->device->generation_) return -ENODEV;
  return open_file->device->handle(request, arg, open_file->nonblocking);
}

uint64_t FakeV4l2System::ioctl_calls(unsigned long request) const {
  auto it = calls_.find(request);
  return it == calls_.end() ? 0 : it->second;
}

int FakeV4l2System::mmap(size_t length, int prot, int flags, int fd, off_t offset, void** addr) {
  OpenFile* open_file = file(fd);
  if (open_file == nullptr) return -EBADF;
  FakeV4l2Device& device = *open_file->device;
  if (open_file->generation != device.generation_ || !device.plugged_) return -ENODEV;
  if ((flags & MAP_SHARED) == 0 || (prot & PROT_READ) == 0) return -EINVAL;
  const auto index = static_cast<size_t>(offset) / kOffsetStride;
  if (static_cast<size_t>(offset) % kOffsetStride != 0 || index >= device.buffers_.size() ||
      length > device.buffers_[index].memory->size()) {
    return -EINVAL;
  }
  auto memory = device.buffers_[index].memory;
  *addr = memory->data();
  mappings_[*addr] = Mapping{&device, device.generation_, length, memory};
  ++device.mapped_;
  return 0;
}

int FakeV4l2System::munmap(void* addr, size_t length) {
  auto it = mappings_.find(addr);
  if (it == mappings_.end() || it->second.length != length) return -EINVAL;
  if (it->second.generation == it->second.device->generation_) --it->second.device->mapped_;
  mappings_.erase(it);
  return 0;
}

int FakeV4l2System::poll(pollfd* fds, nfds_t count, int timeout_ms) {
  if (timeout_ms != 0) ++blocking_calls_;
  if (!poll_errors.empty()) {
    const int err = poll_errors.front();
    poll_errors.pop_front();
    return -err;
  }
  int ready = 0;
  for (nfds_t i = 0; i < count; ++i) {
    fds[i].revents = 0;
    OpenFile* open_file = file(fds[i].fd);
    if (open_file == nullptr) {
      fds[i].revents = POLLNVAL;
    } else if (open_file->generation != open_file->device->generation_ ||
               !open_file->device->plugged_) {
      fds[i].revents = POLLERR | POLLHUP | POLLPRI;
    } else if (!open_file->device->streaming_) {
      fds[i].revents = POLLERR;
    } else if (!open_file->device->done_.empty()) {
      fds[i].revents = static_cast<short>(fds[i].events & (POLLIN | POLLRDNORM));
    }
    if (fds[i].revents != 0) ++ready;
  }
  return ready;
}

std::vector<std::string> FakeV4l2System::list_directory(const std::string& path) {
  std::vector<std::string> names;
  const std::string prefix = path + "/";
  auto add = [&](const std::string& entry) {
    if (entry.compare(0, prefix.size(), prefix) != 0) return;
    const std::string rest = entry.substr(prefix.size());
    const std::string name = rest.substr(0, rest.find('/'));
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  };
  for (const auto& [device_path, device] : devices_) add(device_path);
  for (const auto& [link, target] : links_) add(link);
  return names;
}

std::string FakeV4l2System::resolve(const std::string& path) {
  auto link = links_.find(path);
  const std::string target = link == links_.end() ? path : link->second;
  return devices_.count(target) != 0 ? target : std::string();
}

}  // namespace scooter::drivers::v4l2::fake
