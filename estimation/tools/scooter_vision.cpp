// scooter-vision: runs the stereo stage on one pair of image files and writes what it
// saw: the sparse disparity (16-bit PNG, disparity x 16, 0 = none, left-image coordinates
// as StereoBM writes it), the object points, range profile and matched vertical segments as
// CSV, and an overlay.
//   scooter-vision --left L --right R (--calib FILE | --focal-px F --baseline-m B)
//                  [--max-disparity N] [--dense] --out DIR
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "estimation/dense_disparity.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "estimation/vertical_segments.hpp"

namespace {

using namespace scooter::estimation;

constexpr int kExitUsage = 64;    // EX_USAGE
constexpr int kExitData = 65;     // EX_DATAERR
constexpr int kExitNoInput = 66;  // EX_NOINPUT
constexpr int kExitCantCreate = 73;

struct Failure : std::runtime_error {
  Failure(int code_in, const std::string& what) : std::runtime_error(what), code(code_in) {}
  int code;
};

cv::Mat read_image(const std::string& path, const char* which) {
  if (!std::filesystem::exists(path))
    throw Failure(kExitNoInput, std::string(which) + " image " + path + ": no such file");
  cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image.empty()) {
    throw Failure(kExitNoInput,
                  std::string(which) + " image " + path + ": not an image OpenCV can read");
  }
  return image;
}

void write_png(const std::filesystem::path& path, const cv::Mat& image) {
  if (!cv::imwrite(path.string(), image))
    throw Failure(kExitCantCreate, path.string() + ": cannot write");
}

std::ofstream open_csv(const std::filesystem::path& path) {
  std::ofstream out(path);
  if (!out) throw Failure(kExitCantCreate, path.string() + ": cannot write");
  out.precision(9);
  return out;
}

// Sparse or dense CV_16S disparity (x 16) as 16-bit PNG: negative (StereoBM's invalid) -> 0.
cv::Mat as_png16(const cv::Mat& disparity) {
  cv::Mat clipped = cv::max(disparity, 0), out;
  clipped.convertTo(out, CV_16U);
  return out;
}

cv::Mat overlay(const StereoPipeline& pipeline, const StereoObservation& obs,
                const VerticalSegmentStereo& segments) {
  cv::Mat out;
  cv::cvtColor(pipeline.right_grey(), out, cv::COLOR_GRAY2BGR);
  const int dmax = pipeline.params().max_disparity_px;
  cv::Mat lut(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) lut.at<uint8_t>(i) = static_cast<uint8_t>(i);
  cv::Mat colours;
  cv::applyColorMap(lut, colours, cv::COLORMAP_JET);
  for (const StereoMatch& m : pipeline.matcher().matches()) {
    const int index =
        std::clamp(static_cast<int>(m.disparity_px * 255.0f / static_cast<float>(dmax)), 0, 255);
    out.at<cv::Vec3b>(m.y, m.x_right) = colours.at<cv::Vec3b>(index);
  }
  // Matched vertical segments: magenta lines over their right-image extent.
  for (const SegmentMatch& m : segments.matches()) {
    const VerticalSegment& r = segments.right_segments()[static_cast<size_t>(m.right)];
    const int column = static_cast<int>(std::lround(r.column_px));
    cv::line(out, {column, r.top_row}, {column, r.bottom_row}, {255, 0, 255});
  }
  // Object points: a bar per column from the bottom edge, longer for nearer points.
  const double max_range = pipeline.params().max_range_m;
  const int bar = out.rows / 5;
  for (const ObjectPoint& p : obs.points) {
    const double range = (p.position - pipeline.params().head_offset_m).norm();
    const int length = static_cast<int>(bar * std::clamp(1.0 - range / max_range, 0.0, 1.0));
    cv::line(out, {p.column, out.rows - 1}, {p.column, out.rows - 1 - length}, {255, 255, 255});
  }
  return out;
}

int run(int argc, char** argv) {
  CLI::App app{"scooter-vision: the stereo stage on one image pair (issue 5)"};
  std::string left_path, right_path, calib_path, out_dir;
  double focal_px = 0.0, baseline_m = 0.0, camera_height_m = 1.0, pan_deg = 0.0;
  int max_disparity = 64;
  bool dense = false;
  app.add_option("--left", left_path, "left image (any size; grey or colour)")->required();
  app.add_option("--right", right_path, "right image, same size")->required();
  auto* calib =
      app.add_option("--calib", calib_path, "OpenCV stereo calibration (M1 D1 M2 D2 R T)");
  auto* focal = app.add_option("--focal-px", focal_px, "focal length of a rectified pair, px");
  auto* baseline = app.add_option("--baseline-m", baseline_m, "baseline of a rectified pair, m");
  calib->excludes(focal)->excludes(baseline);
  focal->needs(baseline);
  baseline->needs(focal);
  app.add_option("--max-disparity", max_disparity, "largest disparity searched, px")
      ->capture_default_str();
  app.add_option("--camera-height-m", camera_height_m, "optical axes above the floor, m")
      ->capture_default_str();
  app.add_option("--pan-deg", pan_deg, "head angle, deg, + = left")->capture_default_str();
  app.add_flag("--dense", dense,
               "also write dense_disparity.png (DenseDisparity, block-matching SAD)");
  app.add_option("--out", out_dir, "output folder (created)")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  if (calib_path.empty() && focal_px == 0.0) {
    std::fprintf(stderr, "scooter-vision: give --calib FILE or --focal-px F --baseline-m B\n");
    return kExitUsage;
  }

  const cv::Mat left = read_image(left_path, "left");
  const cv::Mat right = read_image(right_path, "right");
  StereoParams params;
  params.camera.width = left.cols;
  params.camera.height = left.rows;
  params.camera.cx_px = (left.cols - 1) / 2.0;
  params.camera.cy_px = (left.rows - 1) / 2.0;
  params.camera.focal_px = calib_path.empty() ? focal_px : 1.0;  // calib: from rectification
  params.camera.baseline_m = calib_path.empty() ? baseline_m : 1.0;
  params.max_disparity_px = max_disparity;
  params.camera_height_m = camera_height_m;
  params.check_unused_matches = true;  // disparity.png: every match left-right checked
  const std::string problem = describe_pair_problem(left, right, params.camera);
  if (!problem.empty()) throw Failure(kExitData, left_path + ", " + right_path + ": " + problem);

  std::unique_ptr<StereoPipeline> pipeline;
  try {
    pipeline = calib_path.empty()
                   ? std::make_unique<StereoPipeline>(params)
                   : std::make_unique<StereoPipeline>(params, load_stereo_calibration(calib_path));
  } catch (const std::invalid_argument& e) {
    throw Failure(kExitUsage, e.what());
  } catch (const std::runtime_error& e) {
    throw Failure(kExitData, e.what());
  }
  StereoObservation obs;
  pipeline->prepare(obs);
  const double pan_rad = pan_deg * 3.14159265358979323846 / 180.0;
  const StereoStatus status = pipeline->process(left, right, pan_rad, 0, obs);
  if (status != StereoStatus::kOk)
    throw Failure(kExitData, std::string("stereo: ") + to_string(status));
  // Vertical segments on the same rectified grey pair, with the pipeline's (rectified) camera.
  std::unique_ptr<VerticalSegmentStereo> segments;
  try {
    segments = std::make_unique<VerticalSegmentStereo>(pipeline->params(), VerticalSegmentParams{});
  } catch (const std::invalid_argument& e) {
    throw Failure(kExitUsage, std::string("vertical segments: ") + e.what());
  }
  const StereoStatus segment_status =
      segments->process(pipeline->left_grey(), pipeline->right_grey(), pan_rad);
  if (segment_status != StereoStatus::kOk) {
    throw Failure(kExitData,
                  describe_segment_input_problem(pipeline->left_grey(), pipeline->right_grey(),
                                                 pipeline->params().camera));
  }

  const std::filesystem::path dir(out_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Failure(kExitCantCreate, out_dir + ": cannot create (" + ec.message() + ")");
  write_png(dir / "disparity.png", as_png16(pipeline->matcher().disparity()));
  {
    std::ofstream csv = open_csv(dir / "object_points.csv");
    csv << "column,disparity_px,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2\n";
    for (const ObjectPoint& p : obs.points) {
      csv << p.column << ',' << p.disparity_px << ',' << p.position.x() << ',' << p.position.y()
          << ',' << p.covariance(0, 0) << ',' << p.covariance(0, 1) << ',' << p.covariance(1, 1)
          << '\n';
    }
  }
  {
    std::ofstream csv = open_csv(dir / "range_profile.csv");
    csv << "bearing_rad,range_m,valid\n";
    for (size_t i = 0; i < obs.profile.range_m.size(); ++i) {
      csv << obs.profile.bearing_rad[i] << ',' << obs.profile.range_m[i] << ','
          << (obs.profile.valid[i] ? 1 : 0) << '\n';
    }
  }
  {
    // One row per matched pair: both columns (px), the right segment's rows, its gradient
    // sign, Eq. (11)'s similarity, the matching cost, the robot-frame position and covariance
    // (Eq. 4-9) and the heights of its ends above the floor.
    std::ofstream csv = open_csv(dir / "segments.csv");
    csv << "left_column_px,right_column_px,top_row,bottom_row,sign,disparity_px,"
           "length_similarity,cost,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2,top_height_m,"
           "bottom_height_m\n";
    for (const SegmentMatch& m : segments->matches()) {
      const VerticalSegment& l = segments->left_segments()[static_cast<size_t>(m.left)];
      const VerticalSegment& r = segments->right_segments()[static_cast<size_t>(m.right)];
      csv << l.column_px << ',' << r.column_px << ',' << r.top_row << ',' << r.bottom_row << ','
          << int{r.sign} << ',' << m.disparity_px << ',' << m.length_similarity << ',' << m.cost
          << ',' << m.position.x() << ',' << m.position.y() << ',' << m.covariance(0, 0) << ','
          << m.covariance(0, 1) << ',' << m.covariance(1, 1) << ',' << m.top_height_m << ','
          << m.bottom_height_m << '\n';
    }
  }
  write_png(dir / "overlay.png", overlay(*pipeline, obs, *segments));
  if (dense) {
    DenseDisparityParams dp;
    dp.num_disparities = (max_disparity + 15) / 16 * 16;
    try {
      DenseDisparity bm(dp, left.cols, left.rows);
      write_png(dir / "dense_disparity.png",
                as_png16(bm.compute(pipeline->left_grey(), pipeline->right_grey())));
    } catch (const std::invalid_argument& e) {
      throw Failure(kExitUsage, std::string("--dense: ") + e.what());
    }
  }
  const MatchStats& s = pipeline->matcher().stats();
  std::printf("features %d, matches %d, object points %zu, profile bins %zu -> %s\n", s.features,
              s.matched, obs.points.size(), obs.profile.range_m.size(), out_dir.c_str());
  const SegmentStats& vs = segments->stats();
  std::printf("vertical segments: %d left, %d right, %d matched -> %s\n", vs.left_segments,
              vs.right_segments, vs.matched, (dir / "segments.csv").c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const Failure& e) {
    std::fprintf(stderr, "scooter-vision: %s\n", e.what());
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooter-vision: %s\n", e.what());
    return 1;
  }
}
