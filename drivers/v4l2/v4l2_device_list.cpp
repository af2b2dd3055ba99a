// Listing V4L2 devices for scooter-cameras (see v4l2_device_list.hpp).
#include "drivers/v4l2/v4l2_device_list.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cstring>

namespace scooter::drivers::v4l2 {
namespace {

// -1 unless name is "video" followed by digits only.
long video_number(const std::string& name) {
  constexpr std::string_view kPrefix = "video";
  if (name.size() <= kPrefix.size() || name.compare(0, kPrefix.size(), kPrefix) != 0) return -1;
  long number = 0;
  for (size_t i = kPrefix.size(); i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9') return -1;
    number = number * 10 + (name[i] - '0');
  }
  return number;
}

std::string text_of(const uint8_t* bytes, size_t size) {
  const auto* chars = reinterpret_cast<const char*>(bytes);
  return std::string(chars, strnlen(chars, size));
}

void query(V4l2System& sys, DeviceListing& device) {
  const int fd = sys.open(device.path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    device.error = std::string("cannot open: ") + std::strerror(-fd) +
                   (fd == -EACCES ? " (add the user to the 'video' group)" : "");
    return;
  }
  v4l2_capability cap{};
  const int ret = xioctl(sys, fd, VIDIOC_QUERYCAP, &cap);
  if (ret < 0) {
    device.error = std::string("VIDIOC_QUERYCAP failed: ") + std::strerror(-ret);
  } else {
    device.card = text_of(cap.card, sizeof(cap.card));
    device.driver = text_of(cap.driver, sizeof(cap.driver));
    device.bus_info = text_of(cap.bus_info, sizeof(cap.bus_info));
    const uint32_t caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
    device.capture = (caps & V4L2_CAP_VIDEO_CAPTURE) != 0 && (caps & V4L2_CAP_STREAMING) != 0;
    if (device.capture) {
      device.formats = enumerate_formats(sys, fd, true);
    } else if ((caps & V4L2_CAP_META_CAPTURE) != 0) {
      device.error = "a metadata node, not a video capture device (use the camera's other node)";
    } else if ((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0) {
      device.error = "a multi-planar capture device (scooterd reads single-planar devices)";
    } else {
      device.error = "not a streaming video capture device";
    }
  }
  (void)sys.close(fd);
}

void add_stable_names(V4l2System& sys, const std::string& dir,
                      std::vector<DeviceListing>& devices) {
  auto names = sys.list_directory(dir);
  std::sort(names.begin(), names.end());
  for (const auto& name : names) {
    const std::string link = dir + "/" + name;
    const std::string target = sys.resolve(link);
    if (target.empty()) continue;
    for (auto& device : devices) {
      if (sys.resolve(device.path) == target) device.stable_names.push_back(link);
    }
  }
}

}  // namespace

std::vector<DeviceListing> list_v4l2_devices(V4l2System& sys, const std::string& dev_root) {
  std::vector<std::pair<long, std::string>> nodes;
  for (const auto& name : sys.list_directory(dev_root)) {
    const long number = video_number(name);
    if (number >= 0) nodes.emplace_back(number, name);
  }
  std::sort(nodes.begin(), nodes.end());
  std::vector<DeviceListing> devices;
  for (const auto& [number, name] : nodes) {
    DeviceListing device;
    device.path = dev_root + "/" + name;
    query(sys, device);
    devices.push_back(std::move(device));
  }
  add_stable_names(sys, dev_root + "/v4l/by-path", devices);
  add_stable_names(sys, dev_root + "/v4l/by-id", devices);
  return devices;
}

void print_device_listing(const std::vector<DeviceListing>& devices, const std::string& dev_root,
                          std::ostream& out) {
  if (devices.empty()) {
    out << "No V4L2 video devices under " << dev_root
        << " (camera unplugged, or the kernel has no V4L2 / uvcvideo support).\n";
    return;
  }
  for (const auto& device : devices) {
    out << device.path;
    if (!device.card.empty()) {
      out << ": " << device.card << " (" << device.driver << ", " << device.bus_info << ")";
    }
    out << "\n";
    for (const auto& name : device.stable_names) out << "    name: " << name << "\n";
    if (!device.error.empty()) {
      out << "    " << device.error << "\n\n";
      continue;
    }
    for (size_t i = 0; i < device.formats.size(); ++i) {
      const auto& format = device.formats[i];
      out << "    [" << i << "]: '" << fourcc_to_string(format.fourcc) << "' ("
          << format.description << (format.compressed ? ", compressed" : "") << ")\n";
      for (const auto& size : format.sizes) {
        out << "        Size: " << (size.discrete ? "Discrete " : "Stepwise ")
            << describe_size(size) << "\n";
        for (const auto& interval : size.intervals) {
          out << "            Interval: " << (interval.discrete ? "Discrete " : "Continuous ")
              << describe_interval(interval) << "\n";
        }
      }
    }
    out << "\n";
  }
}

}  // namespace scooter::drivers::v4l2
