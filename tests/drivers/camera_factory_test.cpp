// The camera backend is chosen by URI: shm:NAME opens the shared-memory ring reader that the
// simulator's HIL mode writes; malformed URIs are clear errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

#include "drivers/stereo_camera_factory.hpp"

namespace scooter::drivers {
namespace {

TEST(CameraFactory, ShmUriOpensTheRingReaderWithTheConfiguredSize) {
  CameraOptions options;
  options.width = 64;
  options.height = 48;
  const std::string name = "factory-test-" + std::to_string(::getpid());
  auto camera = open_stereo_camera("shm:" + name, options);
  ASSERT_NE(camera, nullptr);
  EXPECT_EQ(camera->width(), 64);
  EXPECT_EQ(camera->height(), 48);
}

TEST(CameraFactory, ShmUriWithoutANameIsRefused) {
  try {
    open_stereo_camera("shm:", CameraOptions{});
    FAIL() << "accepted shm: without a name";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("expected shm:NAME"), std::string::npos) << e.what();
  }
}

TEST(CameraFactory, UnknownSchemeListsTheKnownOnes) {
  try {
    open_stereo_camera("usb:0", CameraOptions{});
    FAIL() << "accepted usb:0";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("shm:NAME"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::drivers
