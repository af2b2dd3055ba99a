// scooter-calibrate end to end, as a separate process: rendered chessboard pairs of a known
// rig written as PNG files (and an OpenCV image list) go in; the calibration file comes out,
// recovers the rig, loads with the daemon's reader and drives scooter-vision --calib. Pairs
// without the board in both images are named and skipped; every refusal ends with a clear
// message and its exit status, and never replaces an existing output file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "estimation/rectification.hpp"
#include "tests/unit/estimation/chessboard_scene.hpp"

namespace scooter::estimation {
namespace {

namespace fs = std::filesystem;

struct ToolRun {
  int code;
  std::string output;
};

ToolRun run(const char* binary, const std::string& args) {
  const std::string command = std::string(binary) + " " + args + " 2>&1";
  ToolRun r{-1, {}};
  FILE* pipe = popen(command.c_str(), "r");  // NOLINT(cert-env33-c): the tool under test
  if (pipe == nullptr) return r;
  char buffer[512];
  while (fgets(buffer, sizeof buffer, pipe) != nullptr) r.output += buffer;
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

ToolRun calibrate(const std::string& args) {
  return run(SCOOTER_CALIBRATE_BIN, args);
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The number after `label` in the tool's output, NaN when absent.
double figure_after(const std::string& output, const std::string& label) {
  const size_t at = output.find(label);
  if (at == std::string::npos) return std::nan("");
  return std::atof(output.c_str() + at + label.size());
}

// Twelve good pairs (pose00 .. pose11) plus, third in the list, a pair whose right image
// misses the board; written once for the suite.
class CalibrateTool : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() /
                        ("scooter_calibrate_" +
                         std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                         std::to_string(::getpid())));
    fs::create_directories(*dir_ / "images");
    const testing::ChessboardRig rig;
    const std::vector<testing::BoardPose> poses = testing::twelve_poses(rig);
    std::vector<std::string> names;
    for (size_t i = 0; i < poses.size(); ++i) {
      const std::string n = (i < 10 ? "0" : "") + std::to_string(i);
      const uint32_t seed = static_cast<uint32_t>(2 * i + 1);
      cv::imwrite((*dir_ / "images" / ("left" + n + ".png")).string(),
                  testing::render_view(rig, 1, poses[i], seed));
      cv::imwrite((*dir_ / "images" / ("right" + n + ".png")).string(),
                  testing::render_view(rig, 2, poses[i], seed + 1));
      names.push_back("images/left" + n + ".png");
      names.push_back("images/right" + n + ".png");
    }
    cv::imwrite((*dir_ / "images" / "left_only.png").string(),
                testing::render_view(rig, 1, poses[3], 100));
    cv::imwrite((*dir_ / "images" / "right_blank.png").string(),
                testing::render_view(rig, 2, poses[3], 101, false));
    names.insert(names.begin() + 4, {"images/left_only.png", "images/right_blank.png"});
    std::ofstream list(*dir_ / "stereo_calib.xml");
    list << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<imagelist>\n";
    for (const std::string& n : names) list << "\"" << n << "\"\n";
    list << "</imagelist>\n</opencv_storage>\n";
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string path(const std::string& name) { return (*dir_ / name).string(); }
  static std::string image(const char* side, int i) {
    return path(std::string("images/") + side + (i < 10 ? "0" : "") + std::to_string(i) + ".png");
  }
  static std::string pairs(int from, int to) {
    std::string args;
    for (int i = from; i < to; ++i) args += " " + image("left", i) + " " + image("right", i);
    return args;
  }
  static inline fs::path* dir_ = nullptr;
};

TEST_F(CalibrateTool, FromAnImageListItRecoversTheRigNamesTheSkippedPairAndWritesTheFile) {
  const std::string out = path("from_list.yml");
  const ToolRun r =
      calibrate("--board 9x6 --square-m 0.03 --out " + out + " --list " + path("stereo_calib.xml"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("13 pairs, board 9x6"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("skipped pair 3 (" + path("images/left_only.png") + " " +
                          path("images/right_blank.png") + "): board not found in the right image"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("pairs used (12 of 13)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pair 4 (" + image("left", 2) + " " + image("right", 2) + "): "),
            std::string::npos)
      << r.output;
  EXPECT_LT(figure_after(r.output, "left camera:  RMS"), 0.5) << r.output;
  EXPECT_LT(figure_after(r.output, "right camera: RMS"), 0.5) << r.output;
  EXPECT_LT(figure_after(r.output, "stereo:       RMS"), 0.5) << r.output;
  EXPECT_NEAR(figure_after(r.output, "baseline"), 0.12, 0.0024) << r.output;

  const testing::ChessboardRig rig;
  const StereoCalibration c = load_stereo_calibration(out);
  EXPECT_NEAR(c.M1.at<double>(0, 0), rig.K1(0, 0), 0.01 * rig.K1(0, 0));
  EXPECT_NEAR(c.M1.at<double>(1, 1), rig.K1(1, 1), 0.01 * rig.K1(1, 1));
  EXPECT_NEAR(c.M2.at<double>(0, 0), rig.K2(0, 0), 0.01 * rig.K2(0, 0));
  EXPECT_NEAR(c.M2.at<double>(1, 1), rig.K2(1, 1), 0.01 * rig.K2(1, 1));
  EXPECT_NEAR(cv::norm(c.T), rig.baseline_m, 0.02 * rig.baseline_m);
  EXPECT_EQ(c.image_size, rig.image_size);
  // No temporary file is left beside it.
  for (const fs::directory_entry& e : fs::directory_iterator(*dir_)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }

  // scooter-vision takes it with --calib (rectifies, then runs the stereo stage).
  const ToolRun v =
      run(SCOOTER_VISION_BIN, "--left " + image("left", 0) + " --right " + image("right", 0) +
                                  " --calib " + out + " --out " + path("vision"));
  EXPECT_EQ(v.code, 0) << v.output;
  EXPECT_TRUE(fs::exists(path("vision/disparity.png")));
}

TEST_F(CalibrateTool, FromFilesOnTheCommandLineInXml) {
  const std::string out = path("from_files.xml");
  const ToolRun r = calibrate("--board 9x6 --square-m 0.03 --out " + out + pairs(0, 8));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("pairs used (8 of 8)"), std::string::npos) << r.output;
  EXPECT_NE(read_text(out).find("<opencv_storage>"), std::string::npos);
  const StereoCalibration c = load_stereo_calibration(out);
  EXPECT_NEAR(cv::norm(c.T), 0.12, 0.02 * 0.12);
}

TEST_F(CalibrateTool, FromAFolderThePairsAreMatchedByName) {
  // A folder of the twelve good pairs only (the suite's folder also holds unpaired images).
  const fs::path folder = path("pairs_only");
  fs::create_directories(folder);
  for (int i = 0; i < 12; ++i) {
    for (const char* side : {"left", "right"}) {
      fs::copy_file(image(side, i), folder / fs::path(image(side, i)).filename(),
                    fs::copy_options::overwrite_existing);
    }
  }
  std::ofstream(folder / "README.txt") << "not an image: ignored\n";
  const std::string out = path("from_folder.yml");
  const ToolRun r = calibrate("--board 9x6 --square-m 0.03 --out " + out + " " + folder.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(out));
  EXPECT_NE(r.output.find("left11.png"), std::string::npos) << r.output;
  EXPECT_NEAR(figure_after(r.output, "baseline "), 0.12, 0.12 * 0.02) << r.output;
}

TEST_F(CalibrateTool, AFolderWithUnpairedImagesIsRefusedNamingEach) {
  // The suite's folder: twelve pairs plus left_only.png and right_blank.png.
  const ToolRun r =
      calibrate("--board 9x6 --square-m 0.03 --out " + path("never.yml") + " " + path("images"));
  EXPECT_EQ(r.code, 65) << r.output;
  EXPECT_NE(r.output.find("2 unpaired image(s)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("left_only.png (no right image right_only.png)"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("right_blank.png (no left image of that name)"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(path("never.yml")));
  fs::create_directories(path("empty_folder"));
  const ToolRun e = calibrate("--board 9x6 --square-m 0.03 --out " + path("never.yml") + " " +
                              path("empty_folder"));
  EXPECT_EQ(e.code, 65) << e.output;
  EXPECT_NE(e.output.find("no left/right image pairs"), std::string::npos) << e.output;
}

TEST_F(CalibrateTool, TooFewUsablePairsAreRefusedAndTheOldFileIsKept) {
  const std::string out = path("kept.yml");
  std::ofstream(out) << "previous calibration\n";
  const ToolRun r = calibrate("--board 9x6 --square-m 0.03 --out " + out + pairs(0, 4) + " " +
                              path("images/left_only.png") + " " + path("images/right_blank.png"));
  EXPECT_EQ(r.code, 65) << r.output;
  EXPECT_NE(r.output.find("skipped pair 5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the board was found in both images of 4 of 5 pairs, at least 6 are "
                          "needed"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(read_text(out), "previous calibration\n");
}

TEST_F(CalibrateTool, BadUsageIsRefusedWithTheProblemNamed) {
  const std::string out = " --out " + path("never.yml");
  struct Case {
    std::string args;
    int code;
    std::string words;
  };
  const Case cases[] = {
      {"--board 9by6 --square-m 0.03" + out + pairs(0, 6), 64,
       "--board \"9by6\": expected COLSxROWS"},
      {"--board 2x6 --square-m 0.03" + out + pairs(0, 6), 64, "at least 3 inner corners"},
      {"--board 9x6 --square-m 0" + out + pairs(0, 6), 64,
       "--square-m 0: expected the side of one square in metres, > 0"},
      {"--board 9x6 --square-m -0.03" + out + pairs(0, 6), 64, "--square-m -0.03: expected"},
      {"--board 9x6 --square-m 0.03" + out + pairs(0, 6) + " " + image("left", 7), 64,
       "13 image files, an odd number: expected left and right alternating"},
      {"--board 9x6 --square-m 0.03" + out, 64, "no images: give --list LIST.xml or the files"},
      {"--board 9x6 --square-m 0.03 --out " + path("calib.txt") + pairs(0, 6), 64,
       "expected a .yml, .yaml, .xml or .json file name"},
      {"--board 9x6 --square-m 0.03" + out + " --list " + path("stereo_calib.xml") + pairs(0, 1),
       64, "excludes"},
      {"--square-m 0.03" + out + pairs(0, 6), 64, "--board is required"},
  };
  for (const Case& k : cases) {
    const ToolRun r = calibrate(k.args);
    EXPECT_EQ(r.code, k.code) << k.args << "\n" << r.output;
    EXPECT_NE(r.output.find(k.words), std::string::npos) << k.args << "\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(path("never.yml")));
  EXPECT_EQ(calibrate("--help").code, 0);
}

TEST_F(CalibrateTool, MissingUnreadableAndBadListInputsAreNamed) {
  const std::string head = "--board 9x6 --square-m 0.03 --out " + path("never.yml");
  ToolRun r = calibrate(head + pairs(0, 3) + " " + image("left", 3) + " " + path("nope.png"));
  EXPECT_EQ(r.code, 66) << r.output;
  EXPECT_NE(r.output.find("right image of pair 4, " + path("nope.png") + ": no such file"),
            std::string::npos)
      << r.output;

  std::ofstream(path("not_an_image.png")) << "this is text\n";
  r = calibrate(head + " " + path("not_an_image.png") + " " + image("right", 0));
  EXPECT_EQ(r.code, 66) << r.output;
  EXPECT_NE(r.output.find("left image of pair 1, " + path("not_an_image.png") +
                          ": not an image OpenCV can read"),
            std::string::npos)
      << r.output;

  r = calibrate(head + " --list " + path("no_list.xml"));
  EXPECT_EQ(r.code, 66) << r.output;
  EXPECT_NE(r.output.find("--list " + path("no_list.xml") + ": no such file"), std::string::npos)
      << r.output;

  std::ofstream(path("odd.xml")) << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<imagelist>\n"
                                    "\"images/left00.png\" \"images/right00.png\" "
                                    "\"images/left01.png\"\n</imagelist>\n</opencv_storage>\n";
  r = calibrate(head + " --list " + path("odd.xml"));
  EXPECT_EQ(r.code, 65) << r.output;
  EXPECT_NE(r.output.find("3 image names, an odd number"), std::string::npos) << r.output;

  std::ofstream(path("empty.xml")) << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<imagelist>\n"
                                      "</imagelist>\n</opencv_storage>\n";
  r = calibrate(head + " --list " + path("empty.xml"));
  EXPECT_EQ(r.code, 65) << r.output;
  EXPECT_NE(r.output.find("the list is empty"), std::string::npos) << r.output;

  std::ofstream(path("garbage.xml")) << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<imagel";
  r = calibrate(head + " --list " + path("garbage.xml"));
  EXPECT_EQ(r.code, 65) << r.output;
  EXPECT_NE(r.output.find("--list " + path("garbage.xml") + ": cannot be"), std::string::npos)
      << r.output;

  std::ofstream(path("missing_entry.xml"))
      << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<imagelist>\n"
         "\"images/left00.png\" \"images/gone.png\"\n</imagelist>\n</opencv_storage>\n";
  r = calibrate(head + " --list " + path("missing_entry.xml"));
  EXPECT_EQ(r.code, 66) << r.output;
  EXPECT_NE(r.output.find("right image of pair 1, " + path("images/gone.png") + ": no such file"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(path("never.yml")));
}

TEST_F(CalibrateTool, AnUnwritableOutputIsNamed) {
  const ToolRun r =
      calibrate("--board 9x6 --square-m 0.03 --out " + path("no_such_dir/calib.yml") + pairs(0, 6));
  EXPECT_EQ(r.code, 73) << r.output;
  EXPECT_NE(r.output.find("--out " + path("no_such_dir/calib.yml")), std::string::npos) << r.output;
}

}  // namespace
}  // namespace scooter::estimation
