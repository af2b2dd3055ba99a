// scooter-vision end to end: a ray-cast pair written as PNG files goes in; the 16-bit
// disparity PNG (x 16, left-image coordinates), the CSVs and the overlay come out and agree
// with the scene; missing or mismatched inputs end with a clear message and a non-zero code.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

namespace fs = std::filesystem;

struct ToolRun {
  int code;
  std::string output;
};

ToolRun run_tool(const std::string& args) {
  const std::string command = std::string(SCOOTER_VISION_BIN) + " " + args + " 2>&1";
  ToolRun r{-1, {}};
  FILE* pipe = popen(command.c_str(), "r");  // NOLINT(cert-env33-c): the tool under test
  if (pipe == nullptr) return r;
  char buffer[512];
  while (fgets(buffer, sizeof buffer, pipe) != nullptr) r.output += buffer;
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

class VisionTool : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("scooter_vision_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    CameraModel cam;
    cam.width = 320;
    cam.height = 240;
    cam.focal_px = 250;
    cam.cx_px = 159.5;
    cam.cy_px = 119.5;
    cam.baseline_m = 0.24;
    testing::Scene scene;
    scene.planes.push_back(testing::vertical_wall(-9, 3.0, 9, 3.0, 1.0, 3.0, 5));
    const testing::RenderedPair pair = testing::render(scene, cam);
    cv::imwrite((dir_ / "left.png").string(), pair.left);
    cv::imwrite((dir_ / "right.png").string(), pair.right);
    cv::Mat small(100, 100, CV_8UC1, cv::Scalar(0));
    cv::imwrite((dir_ / "small.png").string(), small);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const char* name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(VisionTool, WritesDisparityCsvsAndOverlayThatAgreeWithTheScene) {
  const ToolRun r = run_tool("--left " + path("left.png") + " --right " + path("right.png") +
                             " --focal-px 250 --baseline-m 0.24 --dense --out " + path("out"));
  ASSERT_EQ(r.code, 0) << r.output;
  const cv::Mat disparity = cv::imread(path("out/disparity.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(disparity.type(), CV_16UC1);
  // Wall at 3 m: disparity 20 px, i.e. 320 in fixed point.
  int valid = 0, close = 0;
  for (int y = 0; y < disparity.rows; ++y) {
    for (int x = 0; x < disparity.cols; ++x) {
      const int v = disparity.at<uint16_t>(y, x);
      if (v == 0) continue;
      ++valid;
      close += std::abs(v - 320) <= 16 ? 1 : 0;
    }
  }
  EXPECT_GT(valid, 1000);
  EXPECT_GE(close, valid * 98 / 100);
  const cv::Mat dense = cv::imread(path("out/dense_disparity.png"), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(dense.type(), CV_16UC1);
  EXPECT_EQ(cv::imread(path("out/overlay.png")).size(), disparity.size());
  std::ifstream points(path("out/object_points.csv"));
  std::string line;
  std::getline(points, line);
  EXPECT_EQ(line, "column,disparity_px,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2");
  int rows = 0, at_three_metres = 0;
  while (std::getline(points, line)) {
    ++rows;
    double column = 0, d = 0, x = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &column, &d, &x) == 3) {
      at_three_metres += std::abs(x - 3.0) < 0.1 ? 1 : 0;
    }
  }
  EXPECT_GT(rows, 250);
  EXPECT_GE(at_three_metres, rows * 98 / 100);
  std::ifstream profile(path("out/range_profile.csv"));
  std::getline(profile, line);
  EXPECT_EQ(line, "bearing_rad,range_m,valid");
}

TEST_F(VisionTool, BadInputsEndWithAClearMessageAndNonZeroStatus) {
  ToolRun r = run_tool("--left " + path("nope.png") + " --right " + path("right.png") +
                       " --focal-px 250 --baseline-m 0.24 --out " + path("out"));
  EXPECT_EQ(r.code, 66);
  EXPECT_NE(r.output.find("nope.png: no such file"), std::string::npos) << r.output;
  r = run_tool("--left " + path("left.png") + " --right " + path("small.png") +
               " --focal-px 250 --baseline-m 0.24 --out " + path("out"));
  EXPECT_EQ(r.code, 65);
  EXPECT_NE(r.output.find("differ in size"), std::string::npos) << r.output;
  r = run_tool("--left " + path("left.png") + " --right " + path("right.png") + " --out " +
               path("out"));
  EXPECT_EQ(r.code, 64);
  EXPECT_NE(r.output.find("--calib"), std::string::npos) << r.output;
  r = run_tool("--left " + path("left.png") + " --right " + path("right.png") +
               " --focal-px 250 --baseline-m 0.24 --max-disparity 500 --out " + path("out"));
  EXPECT_EQ(r.code, 64);
  EXPECT_NE(r.output.find("max_disparity_px = 500"), std::string::npos) << r.output;
  r = run_tool("--left " + path("left.png") + " --right " + path("right.png") + " --calib " +
               path("missing.yml") + " --out " + path("out"));
  EXPECT_EQ(r.code, 65);
  EXPECT_NE(r.output.find("missing.yml"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace scooter::estimation
