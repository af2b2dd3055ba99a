// What scooter-cameras shows: every V4L2 video node under /dev with its stable names
// (/dev/v4l/by-path, /dev/v4l/by-id), identity and capture formats, sizes and rates, in the
// manner of `v4l2-ctl --list-formats-ext`. Goes through the V4l2System seam.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_formats.hpp"
#include "drivers/v4l2/v4l2_system.hpp"

namespace scooter::drivers::v4l2 {

struct DeviceListing {
  std::string path;                       // e.g. /dev/video0
  std::vector<std::string> stable_names;  // by-path and by-id links to it
  std::string card, driver, bus_info;
  bool capture = false;  // single-planar video capture with streaming I/O
  std::string error;     // why it could not be queried, empty if it could
  std::vector<FormatDescription> formats;
};

// The video nodes under dev_root ("video" + number), in number order.
std::vector<DeviceListing> list_v4l2_devices(V4l2System& sys, const std::string& dev_root = "/dev");

// Prints the listing; with no devices, a line saying so.
void print_device_listing(const std::vector<DeviceListing>& devices, const std::string& dev_root,
                          std::ostream& out);

}  // namespace scooter::drivers::v4l2
