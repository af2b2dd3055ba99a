// scooter-vision's vertical-segment outputs end to end: a ray-cast box room as PNG files goes
// in; segments.csv (one row per matched pair, positions at the true box edges) and the
// segments drawn in overlay.png come out, beside the files the tool wrote before.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/unit/estimation/segment_truth.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

namespace fs = std::filesystem;

int run_tool(const std::string& args, std::string& output) {
  const std::string command = std::string(SCOOTER_VISION_BIN) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");  // NOLINT(cert-env33-c): the tool under test
  if (pipe == nullptr) return -1;
  char buffer[512];
  while (fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::vector<double> parse_row(const std::string& line) {
  std::vector<double> values;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, ',')) values.push_back(std::stod(cell));
  return values;
}

TEST(VisionToolSegments, WritesMatchedSegmentsAtTheBoxEdgesAndDrawsThem) {
  const fs::path dir = fs::temp_directory_path() /
                       ("scooter_vision_segments_" +
                        std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  fs::create_directories(dir);
  CameraModel cam;
  cam.width = 320;
  cam.height = 240;
  cam.focal_px = 250;
  cam.cx_px = 159.5;
  cam.cy_px = 119.5;
  cam.baseline_m = 0.24;
  const testing::Scene scene = testing::box_room(1, 1.0);
  const testing::RenderedPair pair = testing::render(scene, cam);
  cv::imwrite((dir / "left.png").string(), pair.left);
  cv::imwrite((dir / "right.png").string(), pair.right);

  std::string output;
  const int code = run_tool(
      "--left " + (dir / "left.png").string() + " --right " + (dir / "right.png").string() +
          " --focal-px 250 --baseline-m 0.24 --max-disparity 48 --out " + (dir / "out").string(),
      output);
  ASSERT_EQ(code, 0) << output;
  EXPECT_NE(output.find("vertical segments:"), std::string::npos) << output;
  for (const char* name : {"disparity.png", "object_points.csv", "range_profile.csv"}) {
    EXPECT_TRUE(fs::exists(dir / "out" / name)) << name;
  }

  std::ifstream csv(dir / "out" / "segments.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "left_column_px,right_column_px,top_row,bottom_row,sign,disparity_px,"
            "length_similarity,cost,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2,top_height_m,"
            "bottom_height_m");
  // Every row: 15 finite fields, disparity = left - right column, depth = f B / d, a positive
  // definite covariance; and each segment near one of the scene's true edges.
  const std::vector<testing::TrueEdge> edges = testing::true_edges(scene);
  int rows = 0, near_edge = 0;
  std::vector<std::pair<int, int>> drawn;  // (column, middle row) in the right image
  for (std::string line; std::getline(csv, line);) {
    const std::vector<double> v = parse_row(line);
    ASSERT_EQ(v.size(), 15u) << line;
    ++rows;
    EXPECT_NEAR(v[5], v[0] - v[1], 1e-3) << line;
    EXPECT_NEAR(v[8], 250 * 0.24 / v[5], 1e-3 * v[8]) << line;  // no pan, no head offset
    EXPECT_GT(v[10], 0.0);
    EXPECT_GT(v[10] * v[12] - v[11] * v[11], 0.0) << line;
    for (const testing::TrueEdge& e : edges) {
      // Head frame (forward, left) against the renderer's (X right, Z forward).
      if (std::hypot(v[8] - e.z, v[9] + e.x) < 0.1) {
        ++near_edge;
        break;
      }
    }
    drawn.emplace_back(static_cast<int>(std::lround(v[1])), static_cast<int>((v[2] + v[3]) / 2));
  }
  EXPECT_GE(rows, 4);
  EXPECT_GE(near_edge, rows - 1) << near_edge << " of " << rows << " within 10 cm of an edge";

  // The overlay marks each matched segment in magenta over the right image.
  const cv::Mat overlay = cv::imread((dir / "out" / "overlay.png").string());
  ASSERT_EQ(overlay.size(), pair.right.size());
  for (auto [column, row] : drawn) {
    EXPECT_EQ(overlay.at<cv::Vec3b>(row, column), cv::Vec3b(255, 0, 255))
        << "column " << column << " row " << row;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace scooter::estimation
