// The daemon's own PNG and JPEG calls (drivers/image_codec.*): what they write OpenCV reads back
// pixel for pixel, what OpenCV writes they read, Motion-JPEG frames without Huffman tables
// decode, and broken input is refused with the reason.
#include "drivers/image_codec.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace scooter::drivers {
namespace {

using ::testing::HasSubstr;

cv::Mat pattern(int w, int h) {
  cv::Mat m(h, w, CV_8UC1);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) m.at<uint8_t>(r, c) = static_cast<uint8_t>(r * 7 + c * 3);
  }
  return m;
}

bool same(const cv::Mat& a, const cv::Mat& b) {
  return a.size == b.size && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

TEST(ImageCodec, PngRoundTripsAndOpenCvReadsItPixelForPixel) {
  const cv::Mat image = pattern(64, 48);
  for (int level : {0, 1, 9}) {
    std::vector<uint8_t> png;
    std::string error;
    ASSERT_TRUE(encode_png(image, level, png, &error)) << error;
    cv::Mat back;
    ASSERT_TRUE(decode_png(png, back, &error)) << error;
    EXPECT_TRUE(same(back, image));
    EXPECT_TRUE(same(cv::imdecode(png, cv::IMREAD_UNCHANGED), image));
  }
  // A region of a larger image (a stride wider than the row) is written as it looks.
  const cv::Mat big = pattern(100, 60);
  std::vector<uint8_t> png;
  ASSERT_TRUE(encode_png(big(cv::Rect(10, 5, 40, 30)), 1, png, nullptr));
  cv::Mat back;
  ASSERT_TRUE(decode_png(png, back, nullptr));
  EXPECT_TRUE(same(back, big(cv::Rect(10, 5, 40, 30)).clone()));
}

TEST(ImageCodec, ReadsGreyPngsOpenCvWrote) {
  const cv::Mat image = pattern(33, 17);
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", image, png, {cv::IMWRITE_PNG_COMPRESSION, 3}));
  cv::Mat back;
  std::string error;
  ASSERT_TRUE(decode_png(png, back, &error)) << error;
  EXPECT_TRUE(same(back, image));
  cv::Mat wide;  // 16-bit grey: scaled to 8 bits as OpenCV's IMREAD_GRAYSCALE does
  image.convertTo(wide, CV_16UC1, 257.0);
  ASSERT_TRUE(cv::imencode(".png", wide, png));
  ASSERT_TRUE(decode_png(png, back, &error)) << error;
  EXPECT_TRUE(same(back, image));
}

TEST(ImageCodec, RefusesBrokenOrColourPngsWithTheReason) {
  std::string error;
  cv::Mat out;
  const std::vector<uint8_t> text = {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'};
  EXPECT_FALSE(decode_png(text, out, &error));
  EXPECT_THAT(error, HasSubstr("not a PNG file"));
  std::vector<uint8_t> png;
  ASSERT_TRUE(encode_png(pattern(40, 30), 1, png, nullptr));
  const std::vector<uint8_t> cut(png.begin(), png.begin() + static_cast<long>(png.size() / 2));
  EXPECT_FALSE(decode_png(cut, out, &error));
  EXPECT_THAT(error, HasSubstr("truncated PNG"));
  std::vector<uint8_t> bad = png;
  bad[bad.size() / 2] ^= 0xFF;  // inside the image data: a CRC or zlib error
  EXPECT_FALSE(decode_png(bad, out, &error));
  EXPECT_FALSE(error.empty());
  cv::Mat colour(8, 8, CV_8UC3, cv::Scalar(10, 20, 30));
  ASSERT_TRUE(cv::imencode(".png", colour, png));
  EXPECT_FALSE(decode_png(png, out, &error));
  EXPECT_THAT(error, HasSubstr("a colour PNG: expected grey"));
  EXPECT_FALSE(encode_png(colour, 1, png, &error));
  EXPECT_THAT(error, HasSubstr("expected a non-empty 8-bit grey image"));
  EXPECT_FALSE(encode_png(pattern(4, 4), 10, png, &error));
  EXPECT_THAT(error, HasSubstr("0..9"));
}

TEST(ImageCodec, DecodesJpegToGreyAsOpenCvDoes) {
  cv::Mat colour(48, 64, CV_8UC3);
  cv::randu(colour, 0, 255);
  cv::GaussianBlur(colour, colour, cv::Size(5, 5), 2.0);
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", colour, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90}));
  cv::Mat out;
  std::string error;
  ASSERT_TRUE(decode_jpeg(jpeg, out, &error)) << error;
  EXPECT_TRUE(same(out, cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE)));
}

// A Motion-JPEG frame as many UVC cameras send it: no DHT segment (the decoder must supply
// the standard tables of JPEG Annex K).
TEST(ImageCodec, DecodesAMotionJpegFrameWithoutHuffmanTables) {
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", pattern(64, 48), jpeg,
                           {cv::IMWRITE_JPEG_QUALITY, 90, cv::IMWRITE_JPEG_OPTIMIZE, 0}));
  cv::Mat with_tables;
  ASSERT_TRUE(decode_jpeg(jpeg, with_tables, nullptr));
  std::vector<uint8_t> mjpeg(jpeg.begin(), jpeg.begin() + 2);
  std::size_t i = 2;
  int removed = 0;
  while (i + 4 <= jpeg.size() && jpeg[i] == 0xFF && jpeg[i + 1] != 0xDA) {
    const std::size_t length = (static_cast<std::size_t>(jpeg[i + 2]) << 8) | jpeg[i + 3];
    if (jpeg[i + 1] == 0xC4) {
      ++removed;
    } else {
      mjpeg.insert(mjpeg.end(), jpeg.begin() + static_cast<long>(i),
                   jpeg.begin() + static_cast<long>(i + 2 + length));
    }
    i += 2 + length;
  }
  mjpeg.insert(mjpeg.end(), jpeg.begin() + static_cast<long>(i), jpeg.end());
  ASSERT_GT(removed, 0) << "the encoder wrote no DHT segment to remove";
  cv::Mat out;
  std::string error;
  ASSERT_TRUE(decode_jpeg(mjpeg, out, &error)) << error;
  EXPECT_TRUE(same(out, with_tables));  // OpenCV's encoder uses the standard tables
}

TEST(ImageCodec, RefusesWhatIsNoJpegWithTheReason) {
  cv::Mat out;
  std::string error;
  const std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', 13, 10, 26, 10};
  EXPECT_FALSE(decode_jpeg(png, out, &error));
  EXPECT_THAT(error, HasSubstr("Not a JPEG file"));
  EXPECT_FALSE(decode_jpeg(std::vector<uint8_t>{0xFF}, out, &error));
  EXPECT_THAT(error, HasSubstr("not a JPEG"));
}

}  // namespace
}  // namespace scooter::drivers
