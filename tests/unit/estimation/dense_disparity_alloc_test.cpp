// DenseDisparity::compute allocates nothing after construction (the real-time rule), on a
// textured pair shifted by 12 px, and gives the same answer every time.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <random>

#include "estimation/dense_disparity.hpp"
#include "tests/support/alloc_guard.hpp"

namespace scooter::estimation {
namespace {

TEST(DenseDisparityAlloc, ComputeAllocatesNothing) {
  constexpr int kShift = 12;
  cv::Mat left(480, 640, CV_8UC1), right(480, 640, CV_8UC1);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> grey(30, 220);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) left.at<uint8_t>(y, x) = static_cast<uint8_t>(grey(rng));
    for (int x = 0; x < 640; ++x) {
      right.at<uint8_t>(y, x) = x + kShift < 640 ? left.at<uint8_t>(y, x + kShift) : 0;
    }
  }
  DenseDisparity dense({}, 640, 480);
  const cv::Mat first = dense.compute(left, right).clone();
  {
    scooter::test::ExpectNoAllocations guard("DenseDisparity::compute");
    for (int i = 0; i < 3; ++i) dense.compute(left, right);
    dense.compute(right, left);  // another pair, the same buffers
    dense.compute(left, right);
  }
  EXPECT_EQ(cv::countNonZero(first != dense.disparity()), 0);
  // Regions of interest allocate nothing either, and give the whole image's values there.
  const DisparityRoi rois[] = {{100, 50, 300, 400}, {400, 0, 639, 479}};
  {
    scooter::test::ExpectNoAllocations guard("DenseDisparity::compute(rois)");
    dense.compute(left, right, rois);
    dense.extend(left, right, std::span(rois).first(1));
  }
  const cv::Rect inside(100, 50, 201, 351);
  EXPECT_EQ(cv::countNonZero(first(inside) != dense.disparity()(inside)), 0);
  int right_shift = 0;  // it did real work: within half a pixel of the shift nearly everywhere
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x)
      right_shift += std::abs(first.at<int16_t>(y, x) - kShift * 16) <= 8;
  }
  EXPECT_GT(right_shift, 230000);  // of 563 x 466 = 262358 columns and rows with a full window
}

}  // namespace
}  // namespace scooter::estimation
