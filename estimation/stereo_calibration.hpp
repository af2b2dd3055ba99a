// Stereo calibration from chessboard image pairs (issue 5, item 1): corners found in each
// image (findChessboardCorners, cornerSubPix), each camera calibrated (calibrateCamera), then
// the pair (stereoCalibrate). The result is the StereoCalibration the daemon reads
// (rectification.hpp). Pure computation: images come in as cv::Mat, no files are touched.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "estimation/rectification.hpp"

namespace scooter::estimation {

struct ChessboardCalibrationOptions {
  double square_m = 0.0;  // side of one square of the board
  int min_pairs = 6;      // fewer usable pairs than this are refused (at least 3)
  // true: stereoCalibrate refines both cameras' intrinsics together with R and T
  // (CALIB_USE_INTRINSIC_GUESS); false: each camera's own calibration is kept
  // (CALIB_FIX_INTRINSIC).
  bool refine_intrinsics = true;

  // Throws std::invalid_argument naming the field, its value and what is expected.
  void validate() const;
};

// One left/right pair; name identifies it in messages (the file names, say).
struct ChessboardPair {
  std::string name;
  cv::Mat left, right;  // 8-bit grey (CV_8UC1), or 8-bit BGR/BGRA, which is converted
};

enum class PairSkip {
  kBoardNotFoundLeft,
  kBoardNotFoundRight,
  kBoardNotFoundBoth,
  kSizeDiffers,  // from the first pair's left image, or left and right differ
};

// "board not found in the left image" and so on.
const char* to_string(PairSkip reason);

struct SkippedPair {
  size_t index = 0;  // order in which the pair was added, from 0
  std::string name;
  PairSkip reason = PairSkip::kBoardNotFoundBoth;
  std::string detail;  // e.g. "left 640x480, right 640x480, first pair 320x240"; may be empty
};

struct UsedPair {
  size_t index = 0;
  std::string name;
  double left_rms_px = 0.0;  // this pair's reprojection error after stereoCalibrate
  double right_rms_px = 0.0;
};

// Parses "COLSxROWS" (e.g. "9x6"; 'x' or 'X'), each at least 3. Throws
// std::invalid_argument quoting the text and the expected form.
cv::Size parse_board_corners(const std::string& text);

// The board's inner corners in its own plane (z = 0), row by row as findChessboardCorners
// orders them, square_m apart.
std::vector<cv::Point3f> chessboard_object_points(cv::Size board_corners, double square_m);

// Finds the board's inner corners in one 8-bit grey image to sub-pixel accuracy
// (CALIB_CB_ADAPTIVE_THRESH | CALIB_CB_NORMALIZE_IMAGE, then cornerSubPix with a window that
// fits between neighbouring corners); false when the board is not fully visible.
bool find_chessboard_corners(const cv::Mat& grey, cv::Size board_corners,
                             std::vector<cv::Point2f>& corners);

// Puts `right` in the corner order of `left`. findChessboardCorners may start from a
// different end of the board in the two images when the board looks the same turned by a
// half turn (or, for a square grid, a quarter turn); stereoCalibrate needs the same corner at
// the same index. Of the orderings the board's symmetry allows, keeps the one whose row and
// column directions agree best with the left image's (both cameras see the board from nearly
// the same direction).
void align_corner_order(const std::vector<cv::Point2f>& left, cv::Size board_corners,
                        std::vector<cv::Point2f>& right);

// The corners found so far, pair by pair, so a caller can report each pair as it goes.
class ChessboardDetections {
 public:
  // Throws std::invalid_argument unless both counts are at least 3.
  explicit ChessboardDetections(cv::Size board_corners);

  // Looks for the board in both images. Returns the reason when the pair cannot be used
  // (it is then also listed in skipped()), nothing when it is. Throws std::invalid_argument
  // naming the pair for an empty image or one that is not 8-bit grey/BGR/BGRA.
  std::optional<SkippedPair> add(const ChessboardPair& pair);

  cv::Size board_corners() const { return board_corners_; }
  cv::Size image_size() const { return image_size_; }  // the first pair's; 0x0 before it
  size_t pairs_added() const { return added_; }
  size_t usable() const { return names_.size(); }
  const std::vector<SkippedPair>& skipped() const { return skipped_; }
  // Per usable pair: its index, name and corners in each image (same order in both).
  const std::vector<size_t>& indices() const { return indices_; }
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<std::vector<cv::Point2f>>& left_corners() const { return left_; }
  const std::vector<std::vector<cv::Point2f>>& right_corners() const { return right_; }

 private:
  cv::Size board_corners_;
  cv::Size image_size_;
  size_t added_ = 0;
  std::vector<size_t> indices_;
  std::vector<std::string> names_;
  std::vector<std::vector<cv::Point2f>> left_, right_;
  std::vector<SkippedPair> skipped_;
};

struct ChessboardCalibrationResult {
  StereoCalibration calibration;  // M1 D1 M2 D2 R T and image_size, validated
  double left_rms_px = 0.0;       // calibrateCamera of each camera alone
  double right_rms_px = 0.0;
  double stereo_rms_px = 0.0;  // stereoCalibrate over both cameras' corners
  std::vector<UsedPair> used;
  std::vector<SkippedPair> skipped;
};

// Fewer usable pairs than needed, or a calibration that comes out unusable (non-finite,
// the cameras swapped). The message says what was found and what is needed.
struct CalibrationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Calibrates each camera from its corners (calibrateCamera, k1 k2 p1 p2; k3 fixed at 0),
// then the pair (stereoCalibrate). Throws std::invalid_argument for bad options,
// CalibrationError when fewer than options.min_pairs pairs are usable or the result is
// unusable.
ChessboardCalibrationResult calibrate_stereo(const ChessboardDetections& detections,
                                             const ChessboardCalibrationOptions& options);

// Both steps on pairs held in memory.
ChessboardCalibrationResult calibrate_stereo_from_chessboards(
    const std::vector<ChessboardPair>& pairs, cv::Size board_corners,
    const ChessboardCalibrationOptions& options);

}  // namespace scooter::estimation
