// Choosing a stereo camera backend by URI (see stereo_camera_factory.hpp). Other backends
// (shm:, sim, replay:) join the scheme table here.
#include "drivers/stereo_camera_factory.hpp"

#include <cctype>
#include <stdexcept>

#include "drivers/mock/shm_stereo_camera.hpp"
#include "drivers/replay/replay_stereo_camera.hpp"
#include "drivers/v4l2/v4l2_stereo_camera.hpp"

namespace scooter::drivers {
namespace {

constexpr const char* kKnownSchemes = "v4l2, v4l2:LEFT,RIGHT, v4l2:DEVICE, shm:NAME, replay:DIR";

std::vector<std::string> split_paths(std::string_view list) {
  std::vector<std::string> paths;
  size_t begin = 0;
  while (begin <= list.size()) {
    const size_t comma = list.find(',', begin);
    const size_t end = comma == std::string_view::npos ? list.size() : comma;
    paths.emplace_back(list.substr(begin, end - begin));
    if (comma == std::string_view::npos) break;
    begin = comma + 1;
  }
  return paths;
}

std::unique_ptr<StereoCamera> open_v4l2(std::string_view uri, std::string_view rest,
                                        CameraOptions options, GpioLines* trigger) {
  if (!rest.empty()) {
    options.devices = split_paths(rest);
    const size_t expected = options.side_by_side ? 1 : 2;
    if (options.devices.size() != expected) {
      throw std::runtime_error(
          "camera URI '" + std::string(uri) + "': " + std::to_string(options.devices.size()) +
          " device(s) given, " +
          (options.side_by_side ? "expected one side-by-side device (v4l2:DEVICE)"
                                : "expected left and right (v4l2:LEFT,RIGHT)"));
    }
  }
  try {
    return std::make_unique<v4l2::V4l2StereoCamera>(std::move(options), v4l2::kernel_v4l2_system(),
                                                    trigger);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("camera URI '" + std::string(uri) + "': " + e.what());
  }
}

}  // namespace

bool parse_camera_pixel_format(std::string_view text, CameraPixelFormat* format) {
  std::string upper(text);
  for (auto& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (upper == "GREY") {
    *format = CameraPixelFormat::kGrey;
  } else if (upper == "YUYV") {
    *format = CameraPixelFormat::kYuyv;
  } else if (upper == "MJPG") {
    *format = CameraPixelFormat::kMjpg;
  } else {
    return false;
  }
  return true;
}

const char* to_string(CameraPixelFormat format) {
  switch (format) {
    case CameraPixelFormat::kGrey:
      return "GREY";
    case CameraPixelFormat::kYuyv:
      return "YUYV";
    case CameraPixelFormat::kMjpg:
      return "MJPG";
  }
  return "?";
}

std::unique_ptr<StereoCamera> open_stereo_camera(std::string_view uri, const CameraOptions& options,
                                                 GpioLines* trigger) {
  const size_t colon = uri.find(':');
  const std::string_view scheme = uri.substr(0, colon);
  const std::string_view rest =
      colon == std::string_view::npos ? std::string_view() : uri.substr(colon + 1);
  if (scheme == "v4l2") return open_v4l2(uri, rest, options, trigger);
  if (scheme == "shm") {
    if (rest.empty()) {
      throw std::runtime_error("camera URI '" + std::string(uri) + "': expected shm:NAME");
    }
    mock::ShmCameraOptions shm;
    shm.name = std::string(rest);
    shm.width = options.width;
    shm.height = options.height;
    shm.stall_timeout_ns = static_cast<int64_t>(options.stall_timeout_ms * 1e6);
    shm.reopen_backoff_min_ns = static_cast<int64_t>(options.reopen_backoff_ms * 1e6);
    try {
      return std::make_unique<mock::ShmStereoCamera>(shm);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error("camera URI '" + std::string(uri) + "': " + e.what());
    }
  }
  if (scheme == "replay") {
    if (rest.empty()) {
      throw std::runtime_error("camera URI '" + std::string(uri) +
                               "': expected replay:DIR (a recording directory)");
    }
    return std::make_unique<replay::ReplayStereoCamera>(std::string(rest));
  }
  throw std::runtime_error("camera URI '" + std::string(uri) + "': unknown scheme '" +
                           std::string(scheme) + "', expected one of: " + kKnownSchemes);
}

}  // namespace scooter::drivers
