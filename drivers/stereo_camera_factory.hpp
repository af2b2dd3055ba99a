// Choosing a stereo camera backend by URI (DESIGN.md section 6) and the plain options
// every backend takes. drivers/ does not know config/: the daemon fills CameraOptions.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/gpio_lines.hpp"
#include "drivers/stereo_camera.hpp"

namespace scooter::drivers {

enum class CameraPixelFormat : uint8_t { kGrey, kYuyv, kMjpg };

// "GREY", "YUYV", "MJPG" (case-insensitive); nullopt-like false for anything else.
bool parse_camera_pixel_format(std::string_view text, CameraPixelFormat* format);
const char* to_string(CameraPixelFormat format);

struct CameraOptions {
  // Left then right device, or one side-by-side device (left half, right half).
  std::vector<std::string> devices;
  bool side_by_side = false;
  CameraPixelFormat format = CameraPixelFormat::kGrey;
  int width = 640;   // of one camera's image, px (a side-by-side device is 2 * width wide)
  int height = 480;  // px
  double fps = 20.0;
  int buffers = 4;                   // mmap buffers asked for per device
  double pair_tolerance_ms = 5.0;    // left/right timestamps closer than this are a pair
  double stall_timeout_ms = 500.0;   // no frame for this long: the camera is stalled
  double reopen_backoff_ms = 250.0;  // first retry after a lost device; doubles each failure
  double reopen_backoff_max_ms = 8000.0;
};

// Opens a camera backend: "v4l2" (devices from options) or "v4l2:LEFT,RIGHT" /
// "v4l2:DEVICE" (side by side) overriding them, "shm:NAME", or "replay:DIR" (a recording;
// a corrupt one throws replay::RecordingError). trigger, when given and its
// camera_trigger line is configured, is pulsed once per frame. Throws std::runtime_error
// naming the URI for an unknown scheme or invalid options; the device is opened by start().
std::unique_ptr<StereoCamera> open_stereo_camera(std::string_view uri, const CameraOptions& options,
                                                 GpioLines* trigger = nullptr);

}  // namespace scooter::drivers
