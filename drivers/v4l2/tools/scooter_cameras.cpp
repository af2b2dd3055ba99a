// scooter-cameras: lists the V4L2 cameras (node, stable by-path/by-id names, formats, sizes,
// frame rates) so a user can pick the left and right devices for scooterd's config.
#include <CLI/CLI.hpp>
#include <iostream>

#include "drivers/v4l2/v4l2_device_list.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "Lists the V4L2 video devices with their stable names (/dev/v4l/by-path, by-id), capture\n"
      "formats, frame sizes and frame rates, like `v4l2-ctl --list-formats-ext`. Put the\n"
      "by-path names of the left and right cameras into scooterd's [camera] devices.",
      "scooter-cameras"};
  std::string dev_root = "/dev";
  app.add_option("--dev", dev_root, "Directory holding the video nodes")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  using namespace scooter::drivers::v4l2;
  const auto devices = list_v4l2_devices(kernel_v4l2_system(), dev_root);
  print_device_listing(devices, dev_root, std::cout);
  return 0;
}
