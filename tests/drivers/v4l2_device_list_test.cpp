// scooter-cameras' listing through the seam, against fake devices: nodes in number order,
// stable by-path / by-id names, formats, sizes and rates, and nodes that are not cameras.
#include "drivers/v4l2/v4l2_device_list.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sstream>

#include "tests/drivers/v4l2_fake_device.hpp"

namespace scooter::drivers::v4l2::fake {
namespace {

using ::testing::HasSubstr;

TEST(DeviceList, ListsCamerasWithStableNamesFormatsSizesAndRates) {
  FakeV4l2Device cam0({FakeFormat{V4L2_PIX_FMT_YUYV, {{640, 480}, {320, 240}}, {30, 15}},
                       FakeFormat{V4L2_PIX_FMT_MJPEG, {{1280, 720}}, {60}}},
                      "USB Camera L", "usb-0000:00:14.0-1");
  FakeV4l2Device meta({FakeFormat{}}, "USB Camera L", "usb-0000:00:14.0-1");
  meta.capabilities = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
  FakeV4l2Device cam10({FakeFormat{V4L2_PIX_FMT_GREY, {{752, 480}}, {20}}}, "Mono Cam",
                       "platform-mono");
  FakeV4l2System sys;
  sys.add_device("/dev/video10", &cam10);  // registered out of order on purpose
  sys.add_device("/dev/video0", &cam0);
  sys.add_device("/dev/video1", &meta);
  sys.add_link("/dev/v4l/by-path/pci-0000:00:14.0-usb-0:1:1.0-video-index0", "/dev/video0");
  sys.add_link("/dev/v4l/by-id/usb-Acme_USB_Camera_L-video-index0", "/dev/video0");
  sys.add_link("/dev/v4l/by-path/pci-0000:00:14.0-usb-0:1:1.0-video-index1", "/dev/video1");

  const auto devices = list_v4l2_devices(sys, "/dev");
  ASSERT_EQ(devices.size(), 3u);
  EXPECT_EQ(devices[0].path, "/dev/video0");
  EXPECT_EQ(devices[1].path, "/dev/video1");
  EXPECT_EQ(devices[2].path, "/dev/video10");
  EXPECT_TRUE(devices[0].capture);
  EXPECT_EQ(devices[0].card, "USB Camera L");
  EXPECT_EQ(devices[0].driver, "fakecam");
  ASSERT_EQ(devices[0].stable_names.size(), 2u);
  EXPECT_EQ(devices[0].stable_names[0],
            "/dev/v4l/by-path/pci-0000:00:14.0-usb-0:1:1.0-video-index0");
  EXPECT_EQ(devices[0].stable_names[1], "/dev/v4l/by-id/usb-Acme_USB_Camera_L-video-index0");
  ASSERT_EQ(devices[0].formats.size(), 2u);
  EXPECT_EQ(devices[0].formats[0].fourcc, V4L2_PIX_FMT_YUYV);
  ASSERT_EQ(devices[0].formats[0].sizes.size(), 2u);
  ASSERT_EQ(devices[0].formats[0].sizes[1].intervals.size(), 2u);
  EXPECT_EQ(devices[0].formats[0].sizes[1].intervals[1].min_denominator, 15u);
  EXPECT_TRUE(devices[0].formats[1].compressed);
  EXPECT_FALSE(devices[1].capture);
  EXPECT_THAT(devices[1].error, HasSubstr("metadata node"));
  EXPECT_TRUE(devices[2].stable_names.empty());
  EXPECT_EQ(sys.open_fds(), 0u);
  EXPECT_EQ(sys.blocking_calls(), 0);

  std::ostringstream out;
  print_device_listing(devices, "/dev", out);
  const std::string text = out.str();
  EXPECT_THAT(text,
              HasSubstr("/dev/video0: USB Camera L (fakecam, usb-0000:00:14.0-1)\n"
                        "    name: /dev/v4l/by-path/pci-0000:00:14.0-usb-0:1:1.0-video-index0"));
  EXPECT_THAT(text, HasSubstr("    [0]: 'YUYV' (YUYV 4:2:2)\n"
                              "        Size: Discrete 640x480\n"
                              "            Interval: Discrete 30.000 fps (1/30 s)\n"
                              "            Interval: Discrete 15.000 fps (1/15 s)\n"));
  EXPECT_THAT(text, HasSubstr("[1]: 'MJPG' (Motion-JPEG, compressed)"));
  EXPECT_THAT(text,
              HasSubstr("/dev/video1: USB Camera L (fakecam, usb-0000:00:14.0-1)\n"
                        "    name: /dev/v4l/by-path/pci-0000:00:14.0-usb-0:1:1.0-video-index1\n"
                        "    a metadata node"));
  EXPECT_THAT(text, HasSubstr("'GREY' (8-bit Greyscale)\n        Size: Discrete 752x480\n"
                              "            Interval: Discrete 20.000 fps"));
}

TEST(DeviceList, AnUnpluggedNodeIsShownWithWhyItCannotBeRead) {
  FakeV4l2Device cam({FakeFormat{V4L2_PIX_FMT_GREY, {{640, 480}}, {30}}});
  FakeV4l2System sys;
  sys.add_device("/dev/video0", &cam);
  cam.unplug();
  const auto devices = list_v4l2_devices(sys, "/dev");
  ASSERT_EQ(devices.size(), 1u);
  EXPECT_THAT(devices[0].error, HasSubstr("cannot open: No such file or directory"));
}

TEST(DeviceList, SaysSoWhenThereAreNoDevices) {
  FakeV4l2System sys;
  const auto devices = list_v4l2_devices(sys, "/dev");
  EXPECT_TRUE(devices.empty());
  std::ostringstream out;
  print_device_listing(devices, "/dev", out);
  EXPECT_THAT(out.str(), HasSubstr("No V4L2 video devices under /dev"));
}

}  // namespace
}  // namespace scooter::drivers::v4l2::fake
