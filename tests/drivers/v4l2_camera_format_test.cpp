// Format negotiation and conversion of the V4L2 stereo camera: GREY, YUYV (Y plane), MJPG
// (decoded), padded rows, a driver that changes or refuses the format, frame rates,
// capabilities; and the checks of the options and the camera factory.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "drivers/stereo_camera_factory.hpp"
#include "tests/drivers/v4l2_camera_test_support.hpp"

namespace scooter::drivers::v4l2::fake {
namespace {

using FormatTest = StereoFixture;
using ::testing::HasSubstr;

TEST_F(FormatTest, YuyvIsReducedToItsYPlane) {
  options.format = CameraPixelFormat::kYuyv;
  auto& cam = start();
  EXPECT_EQ(left.fourcc(), V4L2_PIX_FMT_YUYV);
  EXPECT_EQ(cam.device(0).format().bytes_per_line, 2 * kWidth);
  produce_pair(0);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 0), 0);
}

TEST_F(FormatTest, YuyvSideBySideIsSplitOnPixelsNotBytes) {
  options.format = CameraPixelFormat::kYuyv;
  use_side_by_side();
  auto& cam = start();
  wide.produce(0);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0, 0), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 0, kWidth), 0);
}

TEST_F(FormatTest, MjpgIsDecoded) {
  options.format = CameraPixelFormat::kMjpg;
  auto& cam = start();
  EXPECT_EQ(left.fourcc(), V4L2_PIX_FMT_MJPEG);
  for (uint32_t i = 0; i < 3; ++i) {
    produce_pair(i * 50 * kMs);
    ASSERT_TRUE(cam.latest(frame));
    EXPECT_LT(smooth_pattern_error(frame.left, i, kWidth), 3.0);
    EXPECT_LT(smooth_pattern_error(frame.right, i, kWidth), 3.0);
  }
  // The comparison can fail: another frame's pattern is far off.
  EXPECT_GT(smooth_pattern_error(frame.left, 0, kWidth), 10.0);
}

TEST_F(FormatTest, MjpgSideBySideIsDecodedOnceAndSplit) {
  options.format = CameraPixelFormat::kMjpg;
  use_side_by_side();
  auto& cam = start();
  wide.produce(0);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_LT(smooth_pattern_error(frame.left, 0, 2 * kWidth, 0), 3.0);
  EXPECT_LT(smooth_pattern_error(frame.right, 0, 2 * kWidth, kWidth), 3.0);
  EXPECT_GT(smooth_pattern_error(frame.right, 0, 2 * kWidth, 0), 10.0);
}

TEST_F(FormatTest, MjpgThatIsNotAJpegIsABufferError) {
  options.format = CameraPixelFormat::kMjpg;
  auto& cam = start();
  left.next_frame_payload = std::vector<uint8_t>{0x00, 0x11, 0x22, 0x33, 0x44, 0x55};
  produce_pair(0);
  EXPECT_FALSE(cam.latest(frame));
  EXPECT_EQ(cam.stats().buffer_errors, 1u);
  EXPECT_EQ(left.count(BufferState::kQueued), 4u);
  produce_pair(50 * kMs);
  EXPECT_TRUE(cam.latest(frame));
}

TEST_F(FormatTest, MjpgOfAnotherSizeIsABufferError) {
  options.format = CameraPixelFormat::kMjpg;
  auto& cam = start();
  std::vector<uint8_t> small;
  ASSERT_TRUE(cv::imencode(".jpg", cv::Mat(16, 16, CV_8UC1, cv::Scalar(90)), small));
  right.next_frame_payload = small;
  produce_pair(0);
  EXPECT_FALSE(cam.latest(frame));
  EXPECT_EQ(cam.stats().buffer_errors, 1u);
  EXPECT_EQ(cam.device_stats(1).buffer_errors, 1u);
  EXPECT_EQ(right.count(BufferState::kQueued), 4u);
  EXPECT_EQ(left.count(BufferState::kQueued), 4u);
  produce_pair(50 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_LT(smooth_pattern_error(frame.right, 1, kWidth), 3.0);
}

TEST_F(FormatTest, PaddedRowsAreAdaptedTo) {
  left.stride_padding = 16;
  auto& cam = start();
  EXPECT_EQ(cam.device(0).format().bytes_per_line, kWidth + 16);
  EXPECT_EQ(cam.device(1).format().bytes_per_line, kWidth);
  produce_pair(0);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);
  EXPECT_EQ(cam.stats().buffer_errors, 0u);
}

TEST_F(FormatTest, AnotherReadableFormatSetByTheDriverIsConvertedFrom) {
  left.substitute_fourcc = V4L2_PIX_FMT_YUYV;  // asked GREY, the driver insists on YUYV
  auto& cam = start();
  EXPECT_EQ(cam.device(0).format().fourcc, V4L2_PIX_FMT_YUYV);
  EXPECT_EQ(cam.device(1).format().fourcc, V4L2_PIX_FMT_GREY);
  produce_pair(0);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 0), 0);
}

TEST_F(FormatTest, AnUnreadableFormatFailsNamingWhatTheDeviceOffers) {
  right.formats = {FakeFormat{V4L2_PIX_FMT_RGB24, {{kWidth, kHeight}, {320, 240}}, {30}}};
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("camera /dev/video2 (Right Camera)"));
  EXPECT_THAT(error, HasSubstr("asked for GREY 64x48, the driver set RGB3 64x48"));
  EXPECT_THAT(error, HasSubstr("the device offers: RGB3 64x48 320x240"));
  EXPECT_EQ(sys.open_fds(), 0u);
  EXPECT_EQ(sys.mappings(), 0u);
}

TEST_F(FormatTest, AChangedSizeFailsNamingWhatTheDeviceOffers) {
  left.formats = {FakeFormat{V4L2_PIX_FMT_GREY, {{32, 24}, {16, 12}}, {30}}};
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("camera /dev/video0 (Left Camera)"));
  EXPECT_THAT(error, HasSubstr("asked for GREY 64x48, the driver set GREY 32x24"));
  EXPECT_THAT(error, HasSubstr("offers: GREY 32x24 16x12"));
}

TEST_F(FormatTest, ARefusedFormatFailsWithTheErrorAndTheOffer) {
  left.refuse_format = true;
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("/dev/video0"));
  EXPECT_THAT(error, HasSubstr("VIDIOC_S_FMT GREY 64x48 refused: Invalid argument"));
  EXPECT_THAT(error, HasSubstr("offers: GREY 64x48 32x24; YUYV 64x48; MJPG 64x48"));
}

TEST_F(FormatTest, TheNearestFrameRateIsTakenAndReported) {
  left.formats[0].fps = {30, 15};  // 20 asked: 15 is nearest
  auto& cam = start();
  EXPECT_DOUBLE_EQ(cam.device(0).frame_rate(), 15.0);
  EXPECT_DOUBLE_EQ(cam.device(1).frame_rate(), 20.0);
}

TEST_F(FormatTest, ADeviceWithoutFrameRateControlStillStreams) {
  left.frame_rate_control = false;
  auto& cam = start();
  EXPECT_DOUBLE_EQ(cam.device(0).frame_rate(), 0.0);
  produce_pair(0);
  EXPECT_TRUE(cam.latest(frame));
}

TEST_F(FormatTest, ANonCaptureNodeIsRefusedNamingIt) {
  right.capabilities = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("camera /dev/video2 (Right Camera): is not a video capture device"));
}

TEST_F(FormatTest, ADeviceWithoutStreamingIsRefusedNamingIt) {
  left.capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("camera /dev/video0 (Left Camera): does not support streaming"));
}

TEST(CameraOptions, AreCheckedNamingTheOptionAndWhatWasExpected) {
  FakeV4l2System sys;
  CameraOptions options;
  options.devices = {"/dev/video0"};
  auto message = [&](const CameraOptions& o) -> std::string {
    try {
      V4l2StereoCamera camera(o, sys);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_THAT(message(options), HasSubstr("devices: 1 given, expected 2 (left and right)"));
  options.devices = {"/dev/video0", "/dev/video0"};
  EXPECT_THAT(message(options), HasSubstr("left and right are both /dev/video0"));
  options.devices = {"/dev/video0"};
  options.side_by_side = true;
  EXPECT_EQ(message(options), "no error");
  options.buffers = 1;
  EXPECT_THAT(message(options), HasSubstr("buffers 1, expected 2..32"));
  options.buffers = 4;
  options.pair_tolerance_ms = 30.0;  // 20 fps: half a period is 25 ms
  EXPECT_THAT(message(options), HasSubstr("pair_tolerance_ms 30"));
  EXPECT_THAT(message(options), HasSubstr("half the frame period (25"));
  options.pair_tolerance_ms = 5.0;
  options.width = 0;
  EXPECT_THAT(message(options), HasSubstr("width 0 px, expected 1..8192"));
  options.width = 640;
  options.fps = 0.0;
  EXPECT_THAT(message(options), HasSubstr("fps 0"));
  options.fps = 20.0;
  options.reopen_backoff_max_ms = 1.0;
  EXPECT_THAT(message(options), HasSubstr("reopen_backoff_max_ms"));
}

TEST(CameraFactory, OpensV4l2AndRefusesUnknownSchemesNamingTheKnownOnes) {
  CameraOptions options;
  options.devices = {"/dev/video0", "/dev/video1"};
  auto camera = open_stereo_camera("v4l2", options);
  ASSERT_NE(camera, nullptr);
  EXPECT_EQ(camera->state(), CameraState::kStopped);  // nothing opened before start()
  EXPECT_NE(open_stereo_camera("v4l2:/dev/a,/dev/b", options), nullptr);
  try {
    open_stereo_camera("usb:/dev/video0", options);
    FAIL() << "no error for an unknown scheme";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("camera URI 'usb:/dev/video0': unknown scheme 'usb'"));
    EXPECT_THAT(e.what(), HasSubstr("v4l2"));
  }
  try {
    open_stereo_camera("v4l2:/dev/a", options);
    FAIL() << "no error for one device without side_by_side";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("camera URI 'v4l2:/dev/a': 1 device(s) given"));
  }
  options.buffers = 0;
  try {
    open_stereo_camera("v4l2", options);
    FAIL() << "no error for 0 buffers";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("camera URI 'v4l2': camera options: buffers 0"));
  }
}

TEST(CameraPixelFormat, ParsesTheThreeNamesOnly) {
  CameraPixelFormat format = CameraPixelFormat::kGrey;
  EXPECT_TRUE(parse_camera_pixel_format("yuyv", &format));
  EXPECT_EQ(format, CameraPixelFormat::kYuyv);
  EXPECT_TRUE(parse_camera_pixel_format("MJPG", &format));
  EXPECT_STREQ(to_string(format), "MJPG");
  EXPECT_FALSE(parse_camera_pixel_format("RGB3", &format));
  EXPECT_EQ(format, CameraPixelFormat::kMjpg);
}

}  // namespace
}  // namespace scooter::drivers::v4l2::fake
