// scooter-calibrate: stereo calibration from chessboard image pairs, written as the OpenCV
// calibration file (M1 D1 M2 D2 R T) that scooterd and scooter-vision --calib read.
//   scooter-calibrate --board COLSxROWS --square-m S --out FILE (--list LIST.xml | L1 R1 ...)
// Pairs where the board is not seen in both images are named and left out; the output is
// checked with the daemon's own reader and then replaced atomically.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "estimation/rectification.hpp"
#include "estimation/stereo_calibration.hpp"
#include "rt/atomic_file.hpp"

namespace {

namespace fs = std::filesystem;
using namespace scooter::estimation;

constexpr int kExitUsage = 64;    // EX_USAGE
constexpr int kExitData = 65;     // EX_DATAERR
constexpr int kExitNoInput = 66;  // EX_NOINPUT
constexpr int kExitCantCreate = 73;

struct Failure : std::runtime_error {
  Failure(int code_in, const std::string& what) : std::runtime_error(what), code(code_in) {}
  int code;
};

// The pairs of a folder: every image whose name contains "left" (any case) with the image of
// the same name with "right" in its place, in name order (OpenCV's samples name them
// left01.jpg, right01.jpg). An image with no partner is an error naming it: a folder with
// unpaired images is not silently calibrated from part of it.
std::vector<std::string> read_image_folder(const fs::path& folder) {
  auto lower = [](std::string t) {
    for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return t;
  };
  const std::vector<std::string> kImage = {".png", ".jpg", ".jpeg", ".bmp",
                                           ".pgm", ".ppm", ".tif",  ".tiff"};
  std::map<std::string, std::string> by_lower;  // lower-case name -> name
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(folder, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    const std::string ext = lower(e.path().extension().string());
    if (std::find(kImage.begin(), kImage.end(), ext) == kImage.end()) continue;
    by_lower[lower(name)] = name;
  }
  if (ec) throw Failure(kExitNoInput, folder.string() + ": cannot be read: " + ec.message());
  std::vector<std::string> images, unpaired;
  std::set<std::string> used;
  for (const auto& [low, name] : by_lower) {
    const size_t at = low.find("left");
    if (at == std::string::npos) continue;
    std::string partner = low;
    partner.replace(at, 4, "right");
    const auto right = by_lower.find(partner);
    if (right == by_lower.end()) {
      unpaired.push_back(name + " (no right image " + partner + ")");
      continue;
    }
    images.push_back((folder / name).string());
    images.push_back((folder / right->second).string());
    used.insert(low);
    used.insert(partner);
  }
  for (const auto& [low, name] : by_lower) {
    if (used.count(low) == 0 && low.find("left") == std::string::npos) {
      unpaired.push_back(name + (low.find("right") != std::string::npos
                                     ? " (no left image of that name)"
                                     : " (neither a left nor a right image)"));
    }
  }
  if (!unpaired.empty()) {
    std::string list;
    for (const std::string& u : unpaired) list += "\n  " + u;
    throw Failure(kExitData, folder.string() + ": " + std::to_string(unpaired.size()) +
                                 " unpaired image(s); name the pairs leftNN/rightNN:" + list);
  }
  if (images.empty()) {
    throw Failure(kExitData, folder.string() +
                                 ": no left/right image pairs (leftNN.png, "
                                 "rightNN.png) in the folder");
  }
  return images;
}

// The image names of OpenCV's image-list file (<imagelist> "a.png" "b.png" ... as the
// stereo_calib sample reads it: the "imagelist" node, else the first top-level sequence),
// made relative to the list's folder.
std::vector<std::string> read_image_list(const std::string& list_path) {
  if (!fs::exists(list_path)) throw Failure(kExitNoInput, "--list " + list_path + ": no such file");
  cv::FileStorage storage;
  try {
    if (!storage.open(list_path, cv::FileStorage::READ))
      throw Failure(kExitData, "--list " + list_path + ": cannot be opened or parsed");
  } catch (const cv::Exception& e) {
    throw Failure(kExitData, "--list " + list_path + ": cannot be parsed: " + e.what());
  }
  const std::vector<std::string> keys = storage.root().keys();
  const bool named = std::find(keys.begin(), keys.end(), "imagelist") != keys.end();
  const cv::FileNode list = named ? storage["imagelist"] : storage.getFirstTopLevelNode();
  if (named && (list.empty() || list.isNone() || (list.isSeq() && list.size() == 0))) {
    throw Failure(kExitData, "--list " + list_path + ": the list is empty");
  }
  if (!list.isSeq()) {
    throw Failure(kExitData, "--list " + list_path +
                                 ": expected an image list, <imagelist>\"left1.png\" "
                                 "\"right1.png\" ...</imagelist>");
  }
  const fs::path folder = fs::path(list_path).parent_path();
  std::vector<std::string> names;
  for (cv::FileNodeIterator it = list.begin(); it != list.end(); ++it) {
    if (!(*it).isString()) {
      throw Failure(kExitData, "--list " + list_path + ": entry " +
                                   std::to_string(names.size() + 1) +
                                   " is not a file name (expected quoted names)");
    }
    const fs::path name((*it).string());
    names.push_back(name.is_absolute() ? name.string() : (folder / name).string());
  }
  if (names.empty()) throw Failure(kExitData, "--list " + list_path + ": the list is empty");
  if (names.size() % 2 != 0) {
    throw Failure(kExitData, "--list " + list_path + ": " + std::to_string(names.size()) +
                                 " image names, an odd number: expected left and right "
                                 "alternating (L1 R1 L2 R2 ...)");
  }
  return names;
}

cv::Mat read_image(const std::string& path, const char* side, size_t pair) {
  const std::string what =
      std::string(side) + " image of pair " + std::to_string(pair + 1) + ", " + path;
  if (!fs::exists(path)) throw Failure(kExitNoInput, what + ": no such file");
  cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (image.empty()) throw Failure(kExitNoInput, what + ": not an image OpenCV can read");
  return image;
}

// What cv::FileStorage will write for this name; anything else is refused up front rather
// than after minutes of corner finding.
bool known_calibration_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  return ext == ".yml" || ext == ".yaml" || ext == ".xml" || ext == ".json";
}

// Writes with the daemon's writer into a temporary file beside the target, reads it back with
// the daemon's reader, then replaces the target atomically (fsync, rename, fsync directory).
void write_calibration(const std::string& out, const StereoCalibration& calibration) {
  const fs::path target(out);
  const fs::path temp =
      target.parent_path() / ("." + target.stem().string() + ".tmp" + std::to_string(::getpid()) +
                              target.extension().string());
  try {
    save_stereo_calibration(temp.string(), calibration);
    load_stereo_calibration(temp.string());
    const std::vector<uint8_t> bytes = scooter::rt::read_file(temp.string());
    scooter::rt::write_file_atomically(out, bytes);
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(temp, ec);
    throw Failure(kExitCantCreate, "--out " + out + ": " + e.what());
  }
  std::error_code ec;
  fs::remove(temp, ec);
}

double rotation_deg(const cv::Mat& rotation) {
  cv::Mat r_vec;
  cv::Rodrigues(rotation, r_vec);
  return cv::norm(r_vec) * 180.0 / 3.14159265358979323846;
}

void print_camera(const char* name, double rms, const cv::Mat& m, const cv::Mat& d) {
  std::printf("%-13s RMS %.3f px   fx %.2f fy %.2f cx %.2f cy %.2f   k1 %.4f k2 %.4f\n", name, rms,
              m.at<double>(0, 0), m.at<double>(1, 1), m.at<double>(0, 2), m.at<double>(1, 2),
              d.at<double>(0), d.at<double>(1));
}

int run(int argc, char** argv) {
  CLI::App app{
      "scooter-calibrate: stereo calibration from chessboard image pairs (issue 5).\n"
      "Finds the board's inner corners in each left/right pair, calibrates each camera and\n"
      "then the pair, prints the reprojection errors and writes the OpenCV calibration file\n"
      "(M1 D1 M2 D2 R T) that scooterd ([stereo] calibration_file) and scooter-vision --calib\n"
      "read. Pairs where the board is not found in both images are named and left out."};
  app.footer(
      "Images are given as pairs, left first: either on the command line (L1 R1 L2 R2 ...)\n"
      "or in OpenCV's image-list file (<imagelist>\"left01.png\" \"right01.png\" ...\n"
      "</imagelist>, names relative to the list's folder), as OpenCV's stereo_calib reads,\n"
      "or as one folder whose images pair by name (left01.png with right01.png; an image\n"
      "without its partner is an error).\n"
      "Example:\n"
      "  scooter-calibrate --board 9x6 --square-m 0.025 --out calib.yml --list stereo.xml\n"
      "Exit status: 0 written, 64 bad usage, 65 bad data (too few usable pairs, bad list),\n"
      "66 missing or unreadable image, 73 output not writable.");
  std::string board_text, out_path, list_path;
  double square_m = 0.0;
  std::vector<std::string> images;
  app.add_option("--board", board_text,
                 "inner corners of the board, COLSxROWS (9x6 for a board of 10x7 squares)")
      ->required();
  app.add_option("--square-m", square_m, "side of one square, m")->required();
  app.add_option("--out", out_path, "calibration file to write (.yml, .yaml, .xml or .json)")
      ->required();
  auto* list = app.add_option("--list", list_path, "OpenCV image-list XML/YAML of the pairs");
  auto* files = app.add_option(
      "images", images, "image files, left and right alternating; or one folder of leftNN/rightNN");
  list->excludes(files);
  files->excludes(list);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }

  cv::Size board;
  try {
    board = parse_board_corners(board_text);
  } catch (const std::invalid_argument& e) {
    throw Failure(kExitUsage, std::string("--") + e.what());
  }
  if (!std::isfinite(square_m) || !(square_m > 0.0)) {
    char value[32];
    std::snprintf(value, sizeof value, "%g", square_m);
    throw Failure(kExitUsage, "--square-m " + std::string(value) +
                                  ": expected the side of one square in metres, > 0");
  }
  if (!known_calibration_extension(out_path)) {
    throw Failure(kExitUsage,
                  "--out " + out_path + ": expected a .yml, .yaml, .xml or .json file name");
  }
  if (list_path.empty() && images.empty()) {
    throw Failure(kExitUsage, "no images: give --list LIST.xml or the files L1 R1 L2 R2 ...");
  }
  if (!list_path.empty()) images = read_image_list(list_path);
  if (images.size() == 1 && fs::is_directory(images[0])) images = read_image_folder(images[0]);
  if (images.size() % 2 != 0) {
    throw Failure(kExitUsage, std::to_string(images.size()) +
                                  " image files, an odd number: expected left and right "
                                  "alternating (L1 R1 L2 R2 ...)");
  }
  // Every file is checked before the slow part starts.
  const size_t pair_count = images.size() / 2;
  for (size_t i = 0; i < images.size(); ++i) {
    if (!fs::exists(images[i])) {
      throw Failure(kExitNoInput, std::string(i % 2 == 0 ? "left" : "right") + " image of pair " +
                                      std::to_string(i / 2 + 1) + ", " + images[i] +
                                      ": no such file");
    }
  }

  std::printf("%zu pairs, board %dx%d inner corners, squares %.4g m\n", pair_count, board.width,
              board.height, square_m);
  ChessboardDetections detections(board);
  for (size_t i = 0; i < pair_count; ++i) {
    ChessboardPair pair;
    pair.name = images[2 * i] + " " + images[2 * i + 1];
    pair.left = read_image(images[2 * i], "left", i);
    pair.right = read_image(images[2 * i + 1], "right", i);
    if (const std::optional<SkippedPair> skip = detections.add(pair)) {
      std::printf("skipped pair %zu (%s): %s%s%s\n", i + 1, pair.name.c_str(),
                  to_string(skip->reason), skip->detail.empty() ? "" : ", ", skip->detail.c_str());
      std::fflush(stdout);
    }
  }

  ChessboardCalibrationOptions options;
  options.square_m = square_m;
  ChessboardCalibrationResult result;
  try {
    result = calibrate_stereo(detections, options);
  } catch (const CalibrationError& e) {
    throw Failure(kExitData, e.what());
  }
  const StereoCalibration& c = result.calibration;
  std::printf("pairs used (%zu of %zu), RMS per pair left/right px:\n", result.used.size(),
              pair_count);
  for (const UsedPair& used : result.used) {
    std::printf("  pair %zu (%s): %.3f / %.3f\n", used.index + 1, used.name.c_str(),
                used.left_rms_px, used.right_rms_px);
  }
  print_camera("left camera:", result.left_rms_px, c.M1, c.D1);
  print_camera("right camera:", result.right_rms_px, c.M2, c.D2);
  std::printf("%-13s RMS %.3f px   baseline %.4f m   rotation %.3f deg   T %.4f %.4f %.4f m\n",
              "stereo:", result.stereo_rms_px, cv::norm(c.T), rotation_deg(c.R), c.T.at<double>(0),
              c.T.at<double>(1), c.T.at<double>(2));
  write_calibration(out_path, c);
  std::printf("wrote %s (%dx%d images)\n", out_path.c_str(), c.image_size.width,
              c.image_size.height);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const Failure& e) {
    std::fprintf(stderr, "scooter-calibrate: %s\n", e.what());
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooter-calibrate: %s\n", e.what());
    return 1;
  }
}
