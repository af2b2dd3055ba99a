// A fake V4L2 capture device behind the V4l2System seam, keeping real V4L2 state: the
// formats, sizes and rates it supports, format negotiation, buffer states (dequeued /
// queued / done), the mmap'd memory it fills with a test pattern, sequence numbers and
// timestamps driven by the test. It injects the faults a real camera shows: a format refused
// or changed, fewer buffers, error-flagged or short buffers, ENODEV (unplug and replug),
// EINTR/EAGAIN, a camera that stalls or falls behind (the test simply produces no frames).
#pragma once

#include <linux/videodev2.h>

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_system.hpp"

namespace scooter::drivers::v4l2::fake {

struct FakeFormat {
  uint32_t fourcc = V4L2_PIX_FMT_GREY;
  std::vector<std::pair<uint32_t, uint32_t>> sizes;  // discrete sizes
  std::vector<uint32_t> fps = {30, 20, 15};          // discrete rates at every size
};

// The test pattern: exact for uncompressed formats (every pixel differs from its
// neighbours and from frame to frame), smooth for MJPG (survives JPEG compression).
uint8_t exact_pattern(uint32_t x, uint32_t y, uint32_t sequence);
uint8_t smooth_pattern(uint32_t x, uint32_t y, uint32_t sequence, uint32_t width, uint32_t height);
inline constexpr uint8_t kPaddingByte = 0xEE;
inline constexpr uint8_t kChromaU = 0x80;
inline constexpr uint8_t kChromaV = 0x40;

enum class BufferState : uint8_t { kDequeued, kQueued, kDone };

class FakeV4l2Device {
 public:
  explicit FakeV4l2Device(std::vector<FakeFormat> formats, std::string card = "Fake Camera",
                          std::string bus_info = "usb-0000:00:14.0-1");

  // --- What the device is (set before the driver opens it). ---
  std::vector<FakeFormat> formats;
  std::string card;
  std::string bus_info;
  uint32_t capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
  bool frame_rate_control = true;

  // --- Faults. ---
  bool refuse_format = false;                 // S_FMT fails with EINVAL
  std::optional<uint32_t> substitute_fourcc;  // S_FMT sets this format instead
  uint32_t stride_padding = 0;                // bytes added to each line
  uint32_t max_buffers = 32;                  // REQBUFS grants at most this many
  // The next produced frame: flagged V4L2_BUF_FLAG_ERROR / bytesused cut to this / its
  // payload replaced by these bytes (MJPG garbage or a JPEG of the wrong size).
  bool next_frame_error = false;
  std::optional<uint32_t> next_frame_bytes;
  std::optional<std::vector<uint8_t>> next_frame_payload;
  // ioctl request -> errno values to return on the next calls, in order.
  std::map<unsigned long, std::deque<int>> injected;

  // --- The test drives the sensor. ---
  // Captures one frame into the oldest queued buffer with this timestamp. Without a queued
  // buffer (or when not streaming) the frame is lost; the sequence number advances anyway,
  // as in a real driver. Returns whether a buffer was filled.
  bool produce(int64_t timestamp_ns);
  void unplug();  // the device disappears: ioctls fail with ENODEV, open with ENOENT
  void replug();  // a new device instance with fresh state

  // --- State the test inspects. ---
  bool plugged() const { return plugged_; }
  bool streaming() const { return streaming_; }
  uint32_t fourcc() const { return fourcc_; }
  uint32_t width() const { return width_; }
  uint32_t height() const { return height_; }
  uint32_t bytes_per_line() const { return bytes_per_line_; }
  double frame_rate() const { return 1.0 * fps_; }
  size_t buffer_count() const { return buffers_.size(); }
  size_t count(BufferState state) const;
  uint32_t sequence() const { return sequence_; }
  uint64_t frames_lost() const { return frames_lost_; }
  int generation() const { return generation_; }

 private:
  friend class FakeV4l2System;
  struct Buffer {
    std::shared_ptr<std::vector<uint8_t>> memory;
    BufferState state = BufferState::kDequeued;
    uint32_t bytes_used = 0;
    uint32_t flags = 0;
    uint32_t sequence = 0;
    timeval timestamp{};
  };

  int handle(unsigned long request, void* arg, bool nonblocking);
  int set_format(v4l2_format* fmt, bool apply);
  void fill(Buffer& buffer);
  void reset_state();
  const FakeFormat* find(uint32_t fourcc) const;

  bool plugged_ = true;
  int generation_ = 0;
  bool streaming_ = false;
  uint32_t fourcc_ = 0, width_ = 0, height_ = 0, bytes_per_line_ = 0, size_image_ = 0;
  uint32_t fps_ = 0;
  std::vector<Buffer> buffers_;
  std::deque<uint32_t> queued_, done_;
  uint32_t sequence_ = 0;
  uint64_t frames_lost_ = 0;
  int mapped_ = 0;
};

class FakeV4l2System final : public V4l2System {
 public:
  // Registers a device node (the fake owns nothing: the test keeps the device alive).
  void add_device(const std::string& path, FakeV4l2Device* device);
  // A symbolic link (by-path / by-id), resolved by resolve() and listed in its directory.
  void add_link(const std::string& link, const std::string& target);
  // Returns these errno values from the next poll() calls.
  std::deque<int> poll_errors;

  int open(const std::string& path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  int mmap(size_t length, int prot, int flags, int fd, off_t offset, void** addr) override;
  int munmap(void* addr, size_t length) override;
  int poll(pollfd* fds, nfds_t count, int timeout_ms) override;
  std::vector<std::string> list_directory(const std::string& path) override;
  std::string resolve(const std::string& path) override;

  size_t open_fds() const { return fds_.size(); }
  size_t mappings() const { return mappings_.size(); }
  // Calls that would have blocked a real kernel: open without O_NONBLOCK, poll with a
  // timeout. The driver must make none.
  int blocking_calls() const { return blocking_calls_; }
  uint64_t ioctl_calls(unsigned long request) const;

 private:
  struct OpenFile {
    FakeV4l2Device* device;
    int generation;
    bool nonblocking;
  };
  struct Mapping {
    FakeV4l2Device* device;
    int generation;
    size_t length;
    std::shared_ptr<std::vector<uint8_t>> memory;  // kept alive while mapped, as the kernel does
  };
  OpenFile* file(int fd);

  std::map<std::string, FakeV4l2Device*> devices_;
  std::map<std::string, std::string> links_;
  std::map<int, OpenFile> fds_;
  std::map<void*, Mapping> mappings_;
  std::map<unsigned long, uint64_t> calls_;
  int next_fd_ = 1000;
  int blocking_calls_ = 0;
};

}  // namespace scooter::drivers::v4l2::fake
