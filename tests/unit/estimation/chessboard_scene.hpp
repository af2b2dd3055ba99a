// Synthetic chessboard pairs with ground truth for the calibration tests: a known stereo rig
// (two sets of intrinsics, small distortion, 0.12 m baseline, a small rotation) looks at a
// printed board at a dozen poses. Each image is the board warped into an ideal pinhole view
// at 4x resolution (warpPerspective), box-filtered down (anti-aliasing), then bent by the
// camera's distortion (remap through undistortPoints) and given a little sensor noise.
#pragma once

#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace scooter::estimation::testing {

struct ChessboardRig {
  cv::Size image_size{640, 480};
  // Camera 1 (left) and camera 2 (right); X2 = R X1 + T.
  cv::Matx33d K1{520.0, 0.0, 322.0, 0.0, 518.0, 238.5, 0.0, 0.0, 1.0};
  cv::Matx<double, 1, 5> D1{-0.06, 0.02, 0.001, -0.0005, 0.0};
  cv::Matx33d K2{514.0, 0.0, 316.5, 0.0, 513.0, 243.0, 0.0, 0.0, 1.0};
  cv::Matx<double, 1, 5> D2{-0.05, 0.015, -0.0008, 0.0004, 0.0};
  cv::Vec3d r_vec{0.01, -0.015, 0.005};  // Rodrigues vector of R
  double baseline_m = 0.12;

  cv::Size board{9, 6};  // inner corners
  double square_m = 0.03;
  int margin_squares = 1;  // white border round the squares, for findChessboardCorners

  cv::Matx33d R() const {
    cv::Matx33d r;
    cv::Rodrigues(r_vec, r);
    return r;
  }
  // Camera 2's centre is baseline_m along camera 1's x axis (to its right).
  cv::Vec3d T() const { return -(R() * cv::Vec3d(baseline_m, 0.0, 0.0)); }
};

// A board pose in camera 1's frame: X_cam1 = rotation * X_board + translation, X_board in
// metres from the first inner corner (x along the columns, y along the rows).
struct BoardPose {
  cv::Matx33d rotation;
  cv::Vec3d translation;
};

// The board's centre at `centre` (camera 1 frame), facing the camera, turned by yaw about
// the vertical, pitch about the horizontal and roll about the line of sight (deg).
inline BoardPose board_pose(const ChessboardRig& rig, const cv::Vec3d& centre, double yaw_deg,
                            double pitch_deg, double roll_deg) {
  const double k = 3.14159265358979323846 / 180.0;
  cv::Matx33d ry, rx, rz;
  cv::Rodrigues(cv::Vec3d(0, yaw_deg * k, 0), ry);
  cv::Rodrigues(cv::Vec3d(pitch_deg * k, 0, 0), rx);
  cv::Rodrigues(cv::Vec3d(0, 0, roll_deg * k), rz);
  const cv::Matx33d rotation = ry * rx * rz;
  const cv::Vec3d board_centre((rig.board.width - 1) * rig.square_m / 2.0,
                               (rig.board.height - 1) * rig.square_m / 2.0, 0.0);
  return {rotation, centre - rotation * board_centre};
}

// Twelve poses at 0.55-1.0 m, tilted up to 30 deg, all fully in view of both cameras.
inline std::vector<BoardPose> twelve_poses(const ChessboardRig& rig) {
  struct P {
    double x, y, z, yaw, pitch, roll;
  };
  const P list[] = {
      {0.06, 0.00, 0.60, 0, 0, 0},        {0.02, -0.04, 0.70, 25, 0, 5},
      {0.10, 0.03, 0.70, -25, 0, -5},     {0.06, -0.05, 0.80, 0, 25, 0},
      {0.05, 0.05, 0.80, 0, -25, 10},     {0.00, 0.00, 0.90, 30, 15, 0},
      {0.12, 0.00, 0.90, -30, -15, 0},    {0.06, 0.08, 1.00, 15, -20, -10},
      {0.06, -0.08, 1.00, -15, 20, 8},    {0.03, 0.02, 0.55, 10, 10, 20},
      {0.09, -0.02, 0.65, -10, -10, -20}, {0.06, 0.00, 1.00, 0, 0, 45},
  };
  std::vector<BoardPose> poses;
  for (const P& p : list) poses.push_back(board_pose(rig, {p.x, p.y, p.z}, p.yaw, p.pitch, p.roll));
  return poses;
}

// The printed board: black and white squares in a white border, `px_per_m` texels per metre;
// texel (u, v) covers board x in [u, u + 1) / px_per_m - margin - square (likewise y), x = 0
// being the first inner corner.
inline cv::Mat board_texture(const ChessboardRig& rig, double px_per_m) {
  const int squares_x = rig.board.width + 1, squares_y = rig.board.height + 1;
  const int square_px = static_cast<int>(std::lround(rig.square_m * px_per_m));
  const int margin_px = rig.margin_squares * square_px;
  cv::Mat texture((squares_y + 2 * rig.margin_squares) * square_px,
                  (squares_x + 2 * rig.margin_squares) * square_px, CV_8UC1, cv::Scalar(235));
  for (int j = 0; j < squares_y; ++j) {
    for (int i = 0; i < squares_x; ++i) {
      if ((i + j) % 2 == 1) continue;  // the corner squares are black
      texture(cv::Rect(margin_px + i * square_px, margin_px + j * square_px, square_px, square_px))
          .setTo(25);
    }
  }
  return texture;
}

// For each pixel of the real (distorted) image, where it falls in the ideal one; kept per
// camera since undistorting every pixel is most of a view's rendering time.
inline const cv::Mat& distortion_map(const cv::Matx33d& K, const cv::Matx<double, 1, 5>& D,
                                     cv::Size size) {
  struct Entry {
    cv::Matx33d K;
    cv::Matx<double, 1, 5> D;
    cv::Size size;
    cv::Mat map;
  };
  static std::vector<Entry> cache;
  for (const Entry& e : cache) {
    if (e.K == K && e.D == D && e.size == size) return e.map;
  }
  std::vector<cv::Point2f> raw, undistorted;
  raw.reserve(static_cast<size_t>(size.area()));
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x)
      raw.emplace_back(static_cast<float>(x), static_cast<float>(y));
  }
  cv::undistortPoints(raw, undistorted, K, D, cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 1e-6));
  cache.push_back({K, D, size, cv::Mat(size, CV_32FC2, undistorted.data()).clone()});
  return cache.back().map;
}

// Camera `camera` (1 = left, 2 = right) of the rig looking at the board at `pose`; with
// show_board = false the same view without the board (for pairs that must be skipped).
inline cv::Mat render_view(const ChessboardRig& rig, int camera, const BoardPose& pose,
                           uint32_t seed, bool show_board = true) {
  const cv::Matx33d K = camera == 1 ? rig.K1 : rig.K2;
  const cv::Matx<double, 1, 5> D = camera == 1 ? rig.D1 : rig.D2;
  const cv::Matx33d rot = camera == 1 ? pose.rotation : rig.R() * pose.rotation;
  const cv::Vec3d t = camera == 1 ? pose.translation : rig.R() * pose.translation + rig.T();
  constexpr int kSuper = 4;
  const cv::Size big(rig.image_size.width * kSuper, rig.image_size.height * kSuper);

  // A smooth, uneven background (a wall behind the board).
  cv::RNG rng(seed);
  cv::Mat coarse(12, 16, CV_8UC1);
  rng.fill(coarse, cv::RNG::UNIFORM, 70, 150);
  cv::Mat ideal_big;
  cv::resize(coarse, ideal_big, big, 0, 0, cv::INTER_CUBIC);

  if (show_board) {
    const double px_per_m = 2000.0;
    const cv::Mat texture = board_texture(rig, px_per_m);
    // The first inner corner is one square in from the squares' outer edge.
    const double margin_m = (rig.margin_squares + 1) * rig.square_m;
    // texel centre (u, v) -> board metres -> ideal pixel of the 4x image (pixel x of the
    // final image is the mean of 4x pixels 4x .. 4x+3, centred at 4x + 1.5).
    const cv::Matx33d texel_to_board(1.0 / px_per_m, 0, 0.5 / px_per_m - margin_m, 0,
                                     1.0 / px_per_m, 0.5 / px_per_m - margin_m, 0, 0, 1);
    const cv::Matx33d plane(rot(0, 0), rot(0, 1), t[0], rot(1, 0), rot(1, 1), t[1], rot(2, 0),
                            rot(2, 1), t[2]);
    const cv::Matx33d to_big(kSuper, 0, 1.5, 0, kSuper, 1.5, 0, 0, 1);
    const cv::Matx33d h = to_big * K * plane * texel_to_board;
    cv::warpPerspective(texture, ideal_big, cv::Mat(h), big, cv::INTER_LINEAR,
                        cv::BORDER_TRANSPARENT);
  }
  cv::Mat ideal;
  cv::resize(ideal_big, ideal, rig.image_size, 0, 0, cv::INTER_AREA);

  const cv::Mat& map = distortion_map(K, D, rig.image_size);
  cv::Mat image;
  cv::remap(ideal, image, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::Mat noise(rig.image_size, CV_16SC1);
  rng.fill(noise, cv::RNG::NORMAL, 0, 1.5);
  cv::Mat noisy;
  image.convertTo(noisy, CV_16SC1);
  noisy += noise;
  noisy.convertTo(image, CV_8UC1);
  return image;
}

// Where camera `camera` sees the inner corners at `pose` (ground truth for the detector).
inline std::vector<cv::Point2f> true_corners(const ChessboardRig& rig, int camera,
                                             const BoardPose& pose) {
  std::vector<cv::Point3f> board;
  for (int r = 0; r < rig.board.height; ++r) {
    for (int c = 0; c < rig.board.width; ++c) {
      board.emplace_back(static_cast<float>(c * rig.square_m), static_cast<float>(r * rig.square_m),
                         0.0f);
    }
  }
  const cv::Matx33d rot = camera == 1 ? pose.rotation : rig.R() * pose.rotation;
  const cv::Vec3d t = camera == 1 ? pose.translation : rig.R() * pose.translation + rig.T();
  cv::Vec3d r_vec;
  cv::Rodrigues(rot, r_vec);
  std::vector<cv::Point2f> image;
  cv::projectPoints(board, r_vec, t, camera == 1 ? rig.K1 : rig.K2, camera == 1 ? rig.D1 : rig.D2,
                    image);
  return image;
}

}  // namespace scooter::estimation::testing
