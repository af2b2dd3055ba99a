// Stereo calibration from chessboard pairs: corner detection per image, calibrateCamera per
// camera, stereoCalibrate for the pair, and the checks that turn OpenCV's silent failures
// (a board seen upside down in one image, swapped cameras, too few views) into messages.
#include "estimation/stereo_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace scooter::estimation {
namespace {

std::string size_text(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

std::string format_double(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", v);
  return buffer;
}

// The image as 8-bit grey, converting BGR/BGRA; refuses anything else naming the pair.
cv::Mat to_grey(const cv::Mat& image, const std::string& pair, const char* side) {
  const std::string where = "pair " + pair + ": " + side + " image ";
  if (image.empty()) throw std::invalid_argument(where + "is empty");
  if (image.depth() != CV_8U) {
    throw std::invalid_argument(where + "has " + std::to_string(image.elemSize1() * 8) +
                                "-bit samples, expected 8-bit");
  }
  if (image.channels() == 1) return image;
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    throw std::invalid_argument(where + "has " + std::to_string(image.channels()) +
                                " channels, expected 1 (grey), 3 (BGR) or 4 (BGRA)");
  }
  return grey;
}

// Index of the corner in row r, column c of a grid `width` corners wide.
size_t grid_index(int r, int c, int width) {
  return static_cast<size_t>(r) * static_cast<size_t>(width) + static_cast<size_t>(c);
}

// Smallest distance between neighbouring corners along the rows and columns, px.
double min_corner_spacing(const std::vector<cv::Point2f>& corners, cv::Size board) {
  double spacing = std::numeric_limits<double>::infinity();
  const int w = board.width;
  for (int r = 0; r < board.height; ++r) {
    for (int c = 0; c < w; ++c) {
      const cv::Point2f p = corners[grid_index(r, c, w)];
      if (c + 1 < w) spacing = std::min(spacing, cv::norm(corners[grid_index(r, c + 1, w)] - p));
      if (r + 1 < board.height) {
        spacing = std::min(spacing, cv::norm(corners[grid_index(r + 1, c, w)] - p));
      }
    }
  }
  return spacing;
}

}  // namespace

void ChessboardCalibrationOptions::validate() const {
  if (!std::isfinite(square_m) || !(square_m > 0.0)) {
    throw std::invalid_argument("chessboard calibration: square_m = " + format_double(square_m) +
                                ", expected a square size > 0 m");
  }
  if (min_pairs < 3) {
    throw std::invalid_argument("chessboard calibration: min_pairs = " + std::to_string(min_pairs) +
                                ", expected at least 3");
  }
}

const char* to_string(PairSkip reason) {
  switch (reason) {
    case PairSkip::kBoardNotFoundLeft:
      return "board not found in the left image";
    case PairSkip::kBoardNotFoundRight:
      return "board not found in the right image";
    case PairSkip::kBoardNotFoundBoth:
      return "board not found in either image";
    case PairSkip::kSizeDiffers:
      return "image size differs from the first pair";
  }
  return "?";
}

cv::Size parse_board_corners(const std::string& text) {
  const std::string expected = "expected COLSxROWS, the board's inner corners, e.g. 9x6";
  const size_t x = text.find_first_of("xX");
  auto number = [&](const std::string& part) {
    if (part.empty() || part.size() > 4 ||
        !std::all_of(part.begin(), part.end(), [](char ch) { return ch >= '0' && ch <= '9'; })) {
      throw std::invalid_argument("board \"" + text + "\": " + expected);
    }
    return std::stoi(part);
  };
  if (x == std::string::npos) throw std::invalid_argument("board \"" + text + "\": " + expected);
  const int cols = number(text.substr(0, x));
  const int rows = number(text.substr(x + 1));
  if (cols < 3 || rows < 3) {
    throw std::invalid_argument(
        "board \"" + text + "\": at least 3 inner corners each way are needed (" + expected + ")");
  }
  return {cols, rows};
}

std::vector<cv::Point3f> chessboard_object_points(cv::Size board, double square_m) {
  std::vector<cv::Point3f> points;
  points.reserve(static_cast<size_t>(board.area()));
  for (int r = 0; r < board.height; ++r) {
    for (int c = 0; c < board.width; ++c) {
      points.emplace_back(static_cast<float>(c * square_m), static_cast<float>(r * square_m), 0.0f);
    }
  }
  return points;
}

bool find_chessboard_corners(const cv::Mat& grey, cv::Size board,
                             std::vector<cv::Point2f>& corners) {
  corners.clear();
  if (!cv::findChessboardCorners(grey, board, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return false;
  }
  if (corners.size() != static_cast<size_t>(board.area())) return false;
  // OpenCV's samples use an 11x11 half-window; a small board in the image needs a smaller
  // one, or the window reaches the next corner and pulls the estimate towards it.
  const double spacing = min_corner_spacing(corners, board);
  const int half = std::clamp(static_cast<int>(spacing * 0.5) - 1, 2, 11);
  cv::cornerSubPix(grey, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01));
  return true;
}

void align_corner_order(const std::vector<cv::Point2f>& left, cv::Size board,
                        std::vector<cv::Point2f>& right) {
  const int w = board.width, h = board.height;
  if (left.size() != grid_index(h, 0, w) || right.size() != left.size()) return;
  // Index into `right` of the corner at row r, column c under each ordering the grid's
  // symmetry allows: as found, a half turn, and for a square grid the two quarter turns.
  auto at = [&](int turn, int r, int c) {
    switch (turn) {
      case 1:
        return (h - 1 - r) * w + (w - 1 - c);
      case 2:
        return c * w + (w - 1 - r);
      case 3:
        return (h - 1 - c) * w + r;
      default:
        return r * w + c;
    }
  };
  auto corner = [&](int turn, int r, int c) { return right[static_cast<size_t>(at(turn, r, c))]; };
  const cv::Point2f row_dir = left[static_cast<size_t>(w - 1)] - left[0];
  const cv::Point2f col_dir = left[grid_index(h - 1, 0, w)] - left[0];
  int best = 0;
  float best_score = -std::numeric_limits<float>::infinity();
  for (int turn = 0; turn < (w == h ? 4 : 2); ++turn) {
    const cv::Point2f origin = corner(turn, 0, 0);
    const float score =
        row_dir.dot(corner(turn, 0, w - 1) - origin) + col_dir.dot(corner(turn, h - 1, 0) - origin);
    if (score > best_score) {
      best_score = score;
      best = turn;
    }
  }
  if (best == 0) return;
  std::vector<cv::Point2f> reordered(right.size());
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) reordered[grid_index(r, c, w)] = corner(best, r, c);
  }
  right.swap(reordered);
}

ChessboardDetections::ChessboardDetections(cv::Size board_corners) : board_corners_(board_corners) {
  if (board_corners.width < 3 || board_corners.height < 3) {
    throw std::invalid_argument("chessboard calibration: board of " + size_text(board_corners) +
                                " inner corners, expected at least 3x3");
  }
}

std::optional<SkippedPair> ChessboardDetections::add(const ChessboardPair& pair) {
  const size_t index = added_++;
  const cv::Mat left = to_grey(pair.left, pair.name, "left");
  const cv::Mat right = to_grey(pair.right, pair.name, "right");
  if (image_size_.area() == 0) image_size_ = left.size();
  auto skip = [&](PairSkip reason, std::string detail) {
    skipped_.push_back({index, pair.name, reason, std::move(detail)});
    return skipped_.back();
  };
  if (left.size() != image_size_ || right.size() != image_size_) {
    return skip(PairSkip::kSizeDiffers, "left " + size_text(left.size()) + ", right " +
                                            size_text(right.size()) + ", first pair " +
                                            size_text(image_size_));
  }
  std::vector<cv::Point2f> l, r;
  const bool in_left = find_chessboard_corners(left, board_corners_, l);
  const bool in_right = find_chessboard_corners(right, board_corners_, r);
  if (!in_left || !in_right) {
    return skip(!in_left && !in_right ? PairSkip::kBoardNotFoundBoth
                : !in_left            ? PairSkip::kBoardNotFoundLeft
                                      : PairSkip::kBoardNotFoundRight,
                {});
  }
  align_corner_order(l, board_corners_, r);
  indices_.push_back(index);
  names_.push_back(pair.name);
  left_.push_back(std::move(l));
  right_.push_back(std::move(r));
  return std::nullopt;
}

ChessboardCalibrationResult calibrate_stereo(const ChessboardDetections& detections,
                                             const ChessboardCalibrationOptions& options) {
  options.validate();
  const size_t usable = detections.usable();
  if (usable < static_cast<size_t>(options.min_pairs)) {
    throw CalibrationError("the board was found in both images of " + std::to_string(usable) +
                           " of " + std::to_string(detections.pairs_added()) + " pairs, at least " +
                           std::to_string(options.min_pairs) +
                           " are needed: take more pairs with the whole board in both images, "
                           "at different distances and tilts");
  }
  const cv::Size size = detections.image_size();
  const std::vector<std::vector<cv::Point3f>> object(
      usable, chessboard_object_points(detections.board_corners(), options.square_m));
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-7);

  ChessboardCalibrationResult result;
  StereoCalibration& c = result.calibration;
  c.image_size = size;
  const int camera_flags = cv::CALIB_FIX_K3;
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    result.left_rms_px = cv::calibrateCamera(object, detections.left_corners(), size, c.M1, c.D1,
                                             rvecs, tvecs, camera_flags, criteria);
  } catch (const cv::Exception& e) {
    throw CalibrationError("calibrating the left camera failed: " + std::string(e.what()));
  }
  try {
    result.right_rms_px = cv::calibrateCamera(object, detections.right_corners(), size, c.M2, c.D2,
                                              rvecs, tvecs, camera_flags, criteria);
  } catch (const cv::Exception& e) {
    throw CalibrationError("calibrating the right camera failed: " + std::string(e.what()));
  }
  cv::Mat essential, fundamental, per_view;
  const int stereo_flags = options.refine_intrinsics
                               ? cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_FIX_K3
                               : cv::CALIB_FIX_INTRINSIC;
  try {
    result.stereo_rms_px = cv::stereoCalibrate(
        object, detections.left_corners(), detections.right_corners(), c.M1, c.D1, c.M2, c.D2, size,
        c.R, c.T, essential, fundamental, per_view, stereo_flags, criteria);
  } catch (const cv::Exception& e) {
    throw CalibrationError("calibrating the pair failed: " + std::string(e.what()));
  }
  for (cv::Mat* m : {&c.M1, &c.D1, &c.M2, &c.D2, &c.R, &c.T}) m->convertTo(*m, CV_64F);
  c.T = c.T.reshape(1, 3);
  if (!std::isfinite(result.stereo_rms_px) || !std::isfinite(result.left_rms_px) ||
      !std::isfinite(result.right_rms_px)) {
    throw CalibrationError("the calibration did not converge (non-finite reprojection error)");
  }
  if (c.T.at<double>(0) > 0.0) {
    throw CalibrationError("the right camera came out to the left of the left one (T.x = " +
                           format_double(c.T.at<double>(0)) +
                           " m): are the left and right images swapped?");
  }
  try {
    validate_calibration(c, "from " + std::to_string(usable) + " chessboard pairs");
  } catch (const std::runtime_error& e) {
    throw CalibrationError(std::string("the calibration is unusable: ") + e.what());
  }
  for (size_t i = 0; i < usable; ++i) {
    const int row = static_cast<int>(i);
    result.used.push_back({detections.indices()[i], detections.names()[i],
                           per_view.at<double>(row, 0), per_view.at<double>(row, 1)});
  }
  result.skipped = detections.skipped();
  return result;
}

ChessboardCalibrationResult calibrate_stereo_from_chessboards(
    const std::vector<ChessboardPair>& pairs, cv::Size board_corners,
    const ChessboardCalibrationOptions& options) {
  options.validate();
  ChessboardDetections detections(board_corners);
  for (const ChessboardPair& pair : pairs) detections.add(pair);
  return calibrate_stereo(detections, options);
}

}  // namespace scooter::estimation
