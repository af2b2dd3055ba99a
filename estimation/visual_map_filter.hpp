// The interpolated visual map and its pose EKF (Sim and Dudek, "Effective Exploration
// Strategies for the Construction of Visual Maps", 003 sections III-IV): each landmark's image
// position as a function of the camera position, interpolated linearly over the Delaunay
// triangulation of its observation positions; a pose-only EKF (x, y, theta) predicted by the
// scooter's motion model and updated with the matched landmarks (Eq. 1-2), adaptive gating
// (Eq. 3-4), and the map update that inserts the matched observations at the estimated pose.
// Pure computation (Eigen, OpenCV images and cv::Subdiv2D); update() is allocation-free after
// set-up, insert() allocates (map stage or a worker, not the localize stage).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <vector>

#include "estimation/attention.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/pose.hpp"
#include "rt/deadline.hpp"

namespace scooter::estimation {

struct VisualMapFilterParams {
  AttentionParams attention;
  int patch_px = 21;                 // appearance neighbourhood edge (odd), as VisualMapParams
  bool subtract_mean = true;         // remove the patch mean before the unit-length normalization
  int pca_dims = 20;                 // principal directions of the first image's candidates kept
  double match_threshold = 0.5;      // largest subspace distance of an appearance match
  double search_radius_px = 60.0;    // a landmark is matched only this near its predicted position
  int min_observations = 6;          // a landmark takes part in the EKF from this many on
  double max_extrapolation_m = 0.3;  // farthest from its triangulation a landmark is predicted
  double min_sigma_px = 1.0;         // floor of each axis of the cross-validation covariance R
  double gate_base = 3.0;            // g_base of Eq. (4), in Mahalanobis sigmas
  double observation_correlation = 0.1;  // assumed between the landmarks of one image (0..1)
  double new_image_distance_m = 0.15;    // a new image only when no map image is this near
  double merge_distance_m = 0.01;        // observations of a landmark this near are one vertex
  int max_landmarks = 1500;              // cap of the map (and of update()'s buffers)
  int prune_after_images = 10;   // a landmark below min_observations unmatched this long goes
  double map_heading_rad = 0.0;  // the fixed camera heading of every map image (003 IV)
  // The camera (pinhole, pixels) and where its pan axis sits in the robot frame.
  double focal_px = 420.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
  Eigen::Vector2d head_offset_m = Eigen::Vector2d(-0.3, 0.0);

  // Throws std::invalid_argument naming the field, its value and what was expected.
  void validate() const;
};

// 003 Eq. (4): g = max(g_base, mean + 2 sigma) of the gating values (Mahalanobis distances,
// the square root of Eq. (3)'s left side, so that g and the values share a unit). values may
// be empty (g = g_base).
double adaptive_gate(const double* values, int count, double gate_base);

// One landmark's image position (u, v) as a function of the camera position: the linear
// (barycentric) interpolant over the Delaunay triangulation of its observation positions.
// The triangulation is cv::Subdiv2D's incremental Delaunay (OpenCV, already a dependency),
// rebuilt from the observations by rebuild(); faces are kept as vertex indices with their
// affine map uv = A c + b, so that evaluate() is a scan over fixed data (no allocation).
class LandmarkInterpolant {
 public:
  struct Face {
    std::array<int, 3> vertex{};
    Eigen::Matrix2d gradient = Eigen::Matrix2d::Zero();        // A = d(u, v) / d(x, y), px per m
    Eigen::Vector2d offset = Eigen::Vector2d::Zero();          // b
    Eigen::Matrix2d to_barycentric = Eigen::Matrix2d::Zero();  // [c1-c0, c2-c0]^-1
    Eigen::Vector2d origin = Eigen::Vector2d::Zero();          // c0
  };
  struct Value {
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    Eigen::Matrix2d gradient = Eigen::Matrix2d::Zero();  // the face's, 003 "nabla h"
    int face = -1;
    double distance_m = 0.0;  // 0 inside the triangulation; else to the nearest face
  };

  // Triangulates the positions (world m, distinct by more than a millimetre) with values uv;
  // leave-one-out cross-validation gives the covariance R of the model (see cpp).
  void rebuild(const std::vector<Eigen::Vector2d>& positions,
               const std::vector<Eigen::Vector2d>& uv, double min_sigma_px);

  // The value at c from the face containing it, or from the nearest face (its plane extended)
  // when c lies outside; nullopt with no face or farther than max_extrapolation_m.
  std::optional<Value> evaluate(const Eigen::Vector2d& c, double max_extrapolation_m) const;

  const std::vector<Face>& faces() const { return faces_; }
  // 003 IV: the cross-validation covariance R (px^2) and how many observations made it.
  const Eigen::Matrix2d& covariance() const { return covariance_; }
  int cross_validated() const { return cross_validated_; }

 private:
  std::vector<Face> faces_;
  Eigen::Matrix2d covariance_ = Eigen::Matrix2d::Identity();
  int cross_validated_ = 0;
};

// A landmark of the visual map: its observations (camera position, image position normalized
// to the map heading, appearance code) and their interpolant.
struct MapLandmark {
  std::vector<Eigen::Vector2d> positions;  // pan-axis positions, world m
  std::vector<Eigen::Vector2d> image_px;   // (u, v) as seen at map_heading_rad
  std::vector<int> merged;                 // observations averaged into each vertex
  Eigen::MatrixXd codes;                   // PCA code of each observation (one column each)
  LandmarkInterpolant interpolant;
  int last_seen_image = 0;  // index of the last map image that matched it
  bool usable = false;      // enough observations, a face and a cross-validation
};

// What one landmark is expected to look like from a pose (003 Eq. 1-2's z-hat and nabla h).
struct PredictedObservation {
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  Eigen::Matrix<double, 2, 3> jacobian = Eigen::Matrix<double, 2, 3>::Zero();  // d z / d pose
  Eigen::Matrix2d r = Eigen::Matrix2d::Identity();                             // R, px^2
  double distance_m = 0.0;  // of the camera position from the triangulation
};

// One landmark matched in an image and what became of it.
struct FilterMatch {
  int landmark = -1;
  int candidate = -1;
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  double code_distance = 0.0;
  double gate_value = 0.0;  // Mahalanobis distance of the innovation
  bool accepted = false;    // passed the adaptive gate and went into the update
};

enum class FilterStatus : uint8_t {
  kUpdated,        // at least one observation passed the gate
  kNoMatches,      // nothing matched or everything was gated out: the prediction stands
  kEmptyMap,       // no landmark is usable yet
  kBadImage,       // wrong size or type: nothing done
  kDeadlineMissed  // the deadline expired before the update (the prediction stands)
};

struct FilterUpdateStats {
  FilterStatus status = FilterStatus::kEmptyMap;
  int candidates = 0;
  int predicted = 0;  // usable landmarks predicted from the current pose
  int matched = 0;
  int accepted = 0;
  double gate = 0.0;  // g of Eq. (4)
  Eigen::Vector3d correction = Eigen::Vector3d::Zero();
};

struct MapInsertStats {
  int image = -1;   // index of the new map image
  int matched = 0;  // observations added to existing landmarks
  int founded = 0;  // new landmarks from the unmatched candidates
  int refused = 0;  // unmatched candidates not founded (the map is full)
  int pruned = 0;   // landmarks dropped for lack of observations
};

class VisualMapFilter {
 public:
  // The image size and the scooter's motion model; the state starts at pose. Throws
  // std::invalid_argument naming the parameter.
  VisualMapFilter(const VisualMapFilterParams& params, const MotionParams& motion, int width,
                  int height, const PoseEstimate& pose);

  // The EKF's plant step from one odometry delta [s lambda psi] (Moon Eq. 1-3).
  void predict(const MotionInput& odometry);

  // 003 IV: candidates of the image (taken with the head at pan_rad), matched to the usable
  // landmarks near their predicted positions, gated (Eq. 3-4) and fused (Eq. 1-2). Never
  // throws or allocates; stops before the fusion when the deadline has expired.
  FilterUpdateStats update(const cv::Mat& grey, double pan_rad, const rt::Deadline& deadline);
  // The same with matches given (landmark, image position): the EKF alone, for tests and for
  // callers with their own matching.
  FilterUpdateStats update_with(const FilterMatch* matches, int count, double pan_rad);

  // 003 IV-B map update: when no map image was taken near the estimated pose, the last
  // update's image becomes one, its matched observations (also the gated-out ones) inserted at
  // the estimated pose, its unmatched candidates founding landmarks. nullopt: an image is near
  // (or the last update had no valid image).
  std::optional<MapInsertStats> update_map();

  // Inserts an image taken from a known pose (training, or the first image of exploration);
  // the first image's candidates give the appearance subspace. Throws std::invalid_argument on
  // a wrong image or a non-finite pose.
  MapInsertStats insert(const cv::Mat& grey, const Eigen::Vector3d& pose, double pan_rad);

  // Whether a map image was taken within new_image_distance_m of the pose's camera position.
  bool has_image_near(const Eigen::Vector3d& pose) const;
  // The observation that landmark would give from the pose with the head at pan_rad.
  std::optional<PredictedObservation> predict_observation(int landmark, const Eigen::Vector3d& pose,
                                                          double pan_rad) const;
  // The pan that turns the camera to the map heading from the estimated heading.
  double pan_to_map_heading() const;
  // The pan axis's world position for a robot pose.
  Eigen::Vector2d camera_position(const Eigen::Vector3d& pose) const;

  const PoseEstimate& pose() const { return pose_; }
  void set_pose(const PoseEstimate& pose);
  const std::vector<MapLandmark>& landmarks() const { return landmarks_; }
  int usable_landmarks() const;
  int images() const { return static_cast<int>(image_positions_.size()); }
  const std::vector<FilterMatch>& last_matches() const { return matches_; }
  const VisualMapFilterParams& params() const { return params_; }

 private:
  // Encodes the candidate's neighbourhood into codes_.col(i); false when it has none.
  bool encode(const cv::Mat& grey, int x, int y, int column);
  int detect_and_encode(const cv::Mat& grey);
  // The observation normalized to the map heading from one seen with heading error delta.
  Eigen::Vector2d heading_shift(const Eigen::Vector2d& uv, double delta_rad) const;
  // Appearance matching of the encoded candidates to the landmarks predicted from pose
  // (usable ones by interpolation, the others by their nearest observation). Each landmark
  // takes its nearest candidate in the subspace, each candidate goes to one landmark.
  int match(const Eigen::Vector3d& pose, double pan_rad, bool usable_only);
  MapInsertStats insert_matched(const Eigen::Vector3d& pose, double pan_rad);
  void add_observation(MapLandmark& landmark, const Eigen::Vector2d& position,
                       const Eigen::Vector2d& uv, const Eigen::VectorXd& code);

  VisualMapFilterParams params_;
  MotionModel motion_;
  int width_, height_;
  PoseEstimate pose_;
  double pan_state_ = 0.0;
  AttentionOperator attention_;
  Eigen::MatrixXd pca_;  // U of 001 Eq. (1), from the first inserted image
  std::vector<MapLandmark> landmarks_;
  std::vector<Eigen::Vector2d> image_positions_;

  // update() buffers, sized in the constructor.
  Eigen::VectorXd patch_;
  Eigen::MatrixXd codes_;                 // one column per candidate
  std::vector<Eigen::Vector2d> cand_px_;  // and its position
  std::vector<uint8_t> cand_valid_;
  int cand_count_ = 0;
  std::vector<FilterMatch> matches_;
  std::vector<double> best_distance_;  // per candidate, during matching
  std::vector<int> best_landmark_;
  std::vector<double> gate_values_;
  std::vector<PredictedObservation> predictions_;
  bool last_image_valid_ = false;
  double last_pan_ = 0.0;
};

}  // namespace scooter::estimation
