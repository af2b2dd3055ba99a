// The appearance-based visual map of Sim and Dudek (001 sections V-VI): landmark candidates
// from the attention operator, encoded by the PCA of their unit-length intensity
// neighbourhoods, tracked over training images of known position (Algorithm 1) into tracked
// landmarks; localization without a prior pose from each matched landmark by the iterative
// subspace reconstruction of its feature vector f = [k p c] (Eq. 1-5, Fig. 6), with a
// cross-validation error model per landmark, median-based outlier rejection and Kalman merging.
// Pure computation (Eigen, OpenCV images); runs outside the real-time loop.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <vector>

#include "estimation/attention.hpp"

namespace scooter::estimation {

struct VisualMapParams {
  AttentionParams attention;
  int patch_px = 21;                  // appearance neighbourhood edge (odd)
  bool subtract_mean = true;          // remove the patch mean before the unit-length normalization
  int pca_dims = 20;                  // principal directions kept of the bootstrap prototypes
  int search_px = 3;                  // Algorithm 1 local search radius about a candidate
  double match_threshold = 0.5;       // largest subspace distance of a match (unit-length patches)
  int min_observations = 8;           // tracked landmarks seen in fewer training images are dropped
  int landmark_rank = 4;              // singular vectors of F kept (Eq. 3)
  double image_weight_per_px = 0.01;  // scale of p in f (k is unit-free, c in metres)
  double pose_weight_per_m = 1.0;     // scale of c in f
  int max_iterations = 500;           // of the reconstruction of c (Fig. 6)
  double convergence_m = 1e-5;        // it stops when c moves less than this
  double outlier_scale = 2.0;         // size of the median ellipse, in its sigmas
  // Smith-Cheeseman consistency of the kept estimates: each within this many sigmas of the merge
  // of the others (their covariances summed); 0: the paper's median ellipse alone.
  double consistency_sigma = 3.0;
  double min_sigma_m = 0.02;  // floor of an error model's standard deviation
  // Training positions along a path (a teach run) leave the direction across it unresolved:
  // the pose-from-landmark model is linear in the pose and learns nothing where its training
  // positions do not vary. A landmark's (and the map's) error model gets unresolved_sigma_m
  // more standard deviation along each principal direction of its training positions whose
  // spread (standard deviation) is below min_spread_m (0: off).
  double min_spread_m = 0.05;
  double unresolved_sigma_m = 1.0;
  // After the merge, the position refined from the matched landmarks' image positions: each
  // landmark's image position modelled as a plane over its training observations within
  // refine_radius_m of the estimate (the paper's local linearity, taken locally instead of over
  // every training position), solved by Gauss-Newton, the landmarks whose image position is
  // further than refine_gate_sigma from their plane left out (0: the merge stands, as the
  // paper).
  double refine_radius_m = 0.3;
  double refine_min_sigma_px = 1.0;  // floor of a plane's residual standard deviation per axis
  double refine_gate_sigma = 3.0;

  // Throws std::invalid_argument naming the field, its value and what was expected.
  void validate() const;
};

// An image of the training set and the position it was taken from (the heading is the map's
// fixed training heading).
struct TrainingImage {
  cv::Mat grey;  // CV_8UC1
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
};

// The unit-length intensity neighbourhood of (x, y) as a column (patch_px^2 values); nullopt
// when the patch leaves the image or is flat (no direction to normalize).
std::optional<Eigen::VectorXd> appearance_vector(const cv::Mat& grey, int x, int y, int patch_px,
                                                 bool subtract_mean);

// Sim and Dudek Eq. (1): the principal directions of the prototypes (one per column), from the
// SVD of their matrix; at most dims columns, fewer when the prototypes span less.
Eigen::MatrixXd principal_directions(const Eigen::MatrixXd& prototypes, int dims);

// The subspace of one tracked landmark's feature vectors (Eq. 3) and the recovery of the
// unknown camera position c of a new observation (Eq. 4-5, Fig. 6). The last two rows of a
// feature vector are c.
class LandmarkSubspace {
 public:
  // features: one f per column (at least 2 columns); rank: singular vectors kept.
  LandmarkSubspace(const Eigen::MatrixXd& features, int rank);

  struct Recovery {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    int iterations = 0;
    bool converged = false;
  };
  // Repeats g = U^T f, f' = U g, c <- c' from c0 until c moves less than tolerance.
  Recovery recover(const Eigen::VectorXd& known, const Eigen::Vector2d& c0, int max_iterations,
                   double tolerance) const;
  // The fixed point of that iteration in closed form: (I - P_cc) c = P_ck k (for tests).
  Eigen::Vector2d fixed_point(const Eigen::VectorXd& known) const;
  const Eigen::MatrixXd& basis() const { return basis_; }

 private:
  Eigen::MatrixXd basis_;  // U_F, the kept columns
  Eigen::Matrix2d cc_;     // U_c U_c^T, the c rows of U_F times their transpose
};

// An approximate transform (Smith and Cheeseman): a position and its covariance.
struct PositionEstimate {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Identity();
};

// 001 VI: the median position (per axis) and the covariance of the estimate of median trace;
// an estimate is kept when its Mahalanobis distance under that covariance is within scale.
std::vector<bool> reject_outliers(const std::vector<PositionEstimate>& estimates, double scale);

// After the median ellipse: while a kept estimate disagrees with the Kalman merge of the other
// kept ones by more than gate_sigma (Mahalanobis under the sum of its covariance and the
// merge's), the worst of them is dropped; at least two are kept. An object moved since training
// gives estimates that agree with each other but not with the rest; an estimate whose error
// model is tight would otherwise dominate the merge. keep is updated in place; returns how many
// were dropped.
int reject_inconsistent(const std::vector<PositionEstimate>& estimates, std::vector<bool>& keep,
                        double gate_sigma);

// Kalman (information-weighted) merge of the kept estimates; nullopt when none is kept.
std::optional<PositionEstimate> merge_estimates(const std::vector<PositionEstimate>& estimates,
                                                const std::vector<bool>& keep);

struct TrackedObservation {
  Eigen::VectorXd encoding;                            // k
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // p
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // c, world metres
};

struct TrackedLandmark {
  Eigen::VectorXd prototype;  // encoding of the candidate that founded it
  std::vector<TrackedObservation> observations;
  // Eq. (6): the cross-validation error model {X, C}.
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Identity();
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  // start of the recovery, world m
};

// One matched candidate of a localization image and what it says.
struct LandmarkMatch {
  int landmark = -1;
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();
  double distance = 0.0;  // in the subspace
  PositionEstimate estimate;
  int iterations = 0;
  bool converged = false;
  bool inlier = false;
};

// The pinhole of the map's camera, for an image whose camera may be turned about the vertical
// axis from the training heading (an unknown heading): the refinement then estimates that yaw.
struct CameraYaw {
  double focal_px = 420.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
};

struct Localization {
  // nullopt: no landmark survived. The refined position when the refinement succeeded (its
  // covariance is the merge's: the landmarks' image errors share the interpolation's error, so
  // the refinement's own covariance would be optimistic), else the merge.
  std::optional<PositionEstimate> estimate;
  std::optional<PositionEstimate> merged;  // the paper's merge of the kept estimates
  bool refined = false;
  int refined_landmarks = 0;  // landmarks within the gate of the refined position
  double yaw_rad = 0.0;       // camera yaw left of the training heading (CameraYaw given)
  std::vector<LandmarkMatch> matches;
  int candidates = 0;
  int inliers = 0;
  // Eq. (7-8): M = C / (G P R); +inf when fewer than two estimates were retained.
  double consistency = 0.0;
};

struct VisualMapStats {
  int training_images = 0;
  int bootstrap_image = -1;
  int prototypes_created = 0;  // tracked landmarks before dropping the rarely seen
  int landmarks = 0;
  double mean_observations = 0.0;
  double mean_cv_sigma_m = 0.0;  // mean sqrt(trace C) of the error models
};

// 001 VI-A: of the images taken over a sweep of orientations, the one of least M (the first of
// equals); -1 when none has a finite M.
int most_consistent(const std::vector<double>& consistency);

// Everything a trained visual map is (to save and load it; estimation/visual_map_file.hpp).
struct VisualMapModel {
  VisualMapParams params;
  int width = 0, height = 0;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();
  Eigen::MatrixXd pca;
  std::vector<TrackedLandmark> landmarks;
  VisualMapStats stats;
  Eigen::Matrix2d training_spread = Eigen::Matrix2d::Zero();  // covariance of the positions
};

// The extra covariance of a set of training positions' unresolved directions (see
// VisualMapParams::min_spread_m): zero when they spread in both.
Eigen::Matrix2d unresolved_covariance(const Eigen::Matrix2d& spread, double min_spread_m,
                                      double unresolved_sigma_m);

class VisualMap {
 public:
  // Learns the map from training images (all of one size, at least 3, distinct positions).
  // Throws std::invalid_argument naming the image and what is wrong.
  VisualMap(const std::vector<TrainingImage>& images, const VisualMapParams& params);
  // A map trained before (a loaded file). Throws std::invalid_argument naming what does not
  // fit (sizes of the subspace, encodings, observations; non-finite values).
  explicit VisualMap(VisualMapModel model);
  VisualMapModel model() const;

  // Position of the camera that took the image: at the map's training heading, or turned
  // about the vertical axis by a small unknown yaw when camera is given (estimated).
  Localization localize(const cv::Mat& grey, const std::optional<CameraYaw>& camera = {});

  const std::vector<TrackedLandmark>& landmarks() const { return landmarks_; }
  const VisualMapStats& stats() const { return stats_; }
  const VisualMapParams& params() const { return params_; }
  int width() const { return width_; }
  int height() const { return height_; }
  const Eigen::Matrix2d& training_spread() const { return training_spread_; }
  const Eigen::MatrixXd& subspace() const { return pca_; }

 private:
  struct Encoded {
    Eigen::MatrixXd codes;  // one column per search position
    std::vector<Eigen::Vector2i> positions;
  };
  // Encodings of every position of the local search about a candidate.
  void encode_search(const cv::Mat& grey, const Candidate& c, Encoded& out) const;
  // The same for localization, in single precision into the preallocated scratch below (codes
  // in codes_f_, positions in search_positions_, in the same order); returns how many.
  Eigen::Index encode_search_f(const cv::Mat& grey, const Candidate& c);
  Eigen::VectorXd feature(const Eigen::VectorXd& k, const Eigen::Vector2d& p,
                          const Eigen::Vector2d& c) const;
  void build_error_model(TrackedLandmark& landmark) const;
  // The refinement of out.estimate (see VisualMapParams::refine_radius_m).
  void refine(Localization& out, const std::optional<CameraYaw>& camera) const;
  // Subspaces and error-model-independent scratch from landmarks_ (both constructors).
  void finish();

  VisualMapParams params_;
  int width_ = 0, height_ = 0;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();  // training centroid; c is stored from it
  AttentionOperator attention_;
  Eigen::MatrixXd pca_;  // U of Eq. (1)
  std::vector<TrackedLandmark> landmarks_;
  std::vector<LandmarkSubspace> subspaces_;
  VisualMapStats stats_;
  Eigen::Matrix2d training_spread_ = Eigen::Matrix2d::Zero();
  // Localization scratch, sized at construction. Single precision: the encoding of 8-bit
  // patches needs no more, and it halves the work of the two products.
  std::vector<float> kernels_f_;     // U, one direction after another (patch rows)
  Eigen::VectorXf direction_sum_f_;  // U^T 1
  int region_stride_ = 0;
  std::vector<float> region_f_;                   // the local search's region of the image
  std::vector<double> region_sum_, region_sum2_;  // its integral images (values, squares)
  std::vector<float> correlation_f_;              // U^T v per direction and offset
  Eigen::MatrixXf protos_f_;                      // the landmarks' prototypes, one per column
  Eigen::VectorXf proto_norm2_f_;                 // their squared norms
  Eigen::MatrixXf codes_f_;                       // encodings k of a local search
  Eigen::VectorXf code_norm2_f_;                  // and squared norms
  Eigen::MatrixXf dots_f_;                        // k . prototype, search position x landmark
  std::vector<Eigen::Vector2i> search_positions_;
};

}  // namespace scooter::estimation
