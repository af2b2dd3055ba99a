// One V4L2 video capture device in mmap streaming mode: QUERYCAP, format negotiation
// (S_FMT and a check of what the driver set), S_PARM frame rate, REQBUFS/QUERYBUF/mmap,
// QBUF, STREAMON, non-blocking DQBUF, re-queue, STREAMOFF + munmap. All system calls go
// through the V4l2System seam. Start-up steps report errors naming the device; the
// streaming calls (dequeue, requeue) return codes and never block or allocate.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_system.hpp"

namespace scooter::drivers::v4l2 {

// The format the driver actually set.
struct DeviceFormat {
  uint32_t fourcc = 0;
  uint32_t width = 0;
  uint32_t height = 0;
  uint32_t bytes_per_line = 0;  // 0 for compressed formats
  uint32_t size_image = 0;
};

// A filled buffer, owned by us until requeue(index).
struct CapturedBuffer {
  uint32_t index = 0;
  const uint8_t* data = nullptr;
  uint32_t bytes_used = 0;
  uint32_t sequence = 0;
  int64_t timestamp_ns = 0;
  bool error_flag = false;       // V4L2_BUF_FLAG_ERROR: the data may be corrupt
  bool monotonic_clock = false;  // V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
};

enum class DequeueResult : uint8_t {
  kBuffer,  // *out filled
  kEmpty,   // no buffer ready (EAGAIN)
  kLost,    // the device is gone (ENODEV): close it
  kFailed,  // another error (*err set)
};

class V4l2Device {
 public:
  V4l2Device(V4l2System& sys, std::string path);
  ~V4l2Device();
  V4l2Device(const V4l2Device&) = delete;
  V4l2Device& operator=(const V4l2Device&) = delete;

  // Opens non-blocking and checks VIDEO_CAPTURE + STREAMING capabilities.
  bool open(std::string* error);
  // Asks for fourcc at width x height. The driver may change things: another of the
  // accepted fourccs or a wider bytes_per_line is taken (with a warning); a size other than
  // asked, a format not accepted or an impossible stride fail, naming what it offered.
  bool set_format(uint32_t fourcc, uint32_t width, uint32_t height,
                  const std::vector<uint32_t>& accepted, std::string* error);
  // S_PARM; a device without frame-rate control keeps its own rate (warning, not error).
  bool set_frame_rate(double fps, std::string* error);
  // REQBUFS(count) + QUERYBUF + mmap each. Fewer than asked is taken; fewer than
  // min_count is an error.
  bool allocate_buffers(int count, int min_count, std::string* error);
  // QBUF all buffers + STREAMON.
  bool stream_on(std::string* error);

  // Non-blocking DQBUF; EINTR retried. Never blocks, never allocates.
  DequeueResult dequeue(CapturedBuffer* out, int* err);
  // QBUF of a buffer we hold: 0 or -errno.
  int requeue(uint32_t index);
  // STREAMOFF, munmap, REQBUFS(0), close. Safe to call at any point (and twice).
  void close();

  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  const std::string& path() const { return path_; }
  const std::string& card() const { return card_; }
  const DeviceFormat& format() const { return format_; }
  double frame_rate() const { return frame_rate_; }
  int buffer_count() const { return static_cast<int>(buffers_.size()); }

 private:
  struct Mapping {
    void* data = nullptr;
    size_t length = 0;
    bool queued = false;
  };

  std::string fail(std::string_view step, int err) const;
  std::string offer() const;

  V4l2System& sys_;
  std::string path_;
  std::string card_;
  int fd_ = -1;
  bool streaming_ = false;
  bool buffers_requested_ = false;
  DeviceFormat format_;
  double frame_rate_ = 0.0;
  std::vector<Mapping> buffers_;
};

}  // namespace scooter::drivers::v4l2
