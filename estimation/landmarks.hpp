// Stable vertical-line landmarks on planar surfaces (Moon, Miura, Shirai, sec. 2.3-4.2; issue 9
// items 2-5): a reference plane's boundary edges predicted in the image with 3-sigma windows
// (Eq. 4-6), its valid dense disparities (Eq. 8-9) fitted as a line in the workspace (Eq. 10),
// its boundary edges found by minimum variance (sec. 3.2), matched vertical segments filtered
// into stable landmarks (sec. 3.3-3.4, Eq. 11), each constrained to its plane by a Kalman
// update (Eq. 12-13) and placed in the world through the boundary edge (Eq. 14-15), and a
// bounded store of landmarks with their observation history. Allocation-free after
// construction; the localize stage runs it through LandmarkTracker (landmark_localizer.hpp).
//
// Frames. World W; robot state x = [x y theta phi] (front wheel, heading, pan; MotionState).
// Head frame: origin at the stereo centre on the pan axis, x forward, y left, turned by
// theta + phi. The paper's camera coordinates (x_c, y_c) = (lateral, depth) are our head
// frame's (y, x): a plane y_c = a + b x_c is forward = a + b * left, and Q(p, l) of Eq. (12)
// is p.x - (a + b p.y). Image positions x_l, x_r are columns relative to the principal point.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <span>
#include <vector>

#include "estimation/dense_disparity.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_params.hpp"
#include "estimation/vertical_segments.hpp"

namespace scooter::estimation {

struct LandmarkParams {
  // Plane detection (sec. 3.1). The dense disparity is StereoBM's of block_size pixels:
  // its neighbouring pixels share most of their window, so pixels per independent
  // measurement = (block_size / sample_step)^2 scales the fit's covariance.
  int block_size = 15;
  int sample_step = 2;         // every n-th row and column enters the line fit
  int min_plane_pixels = 400;  // valid disparities (sampled) a plane needs
  // A disparity bias common to a whole plane (sub-pixel interpolation, calibration), px: it
  // does not average out over the plane's pixels and bounds the line fit's covariance.
  double disparity_bias_px = 0.05;
  double max_incidence_deg = 60;  // planes seen more obliquely are not detected
  double min_window_px = 3.0;     // half-width floor of an edge's search window (Eq. 6)
  // Boundary edges (sec. 3.2): a row's boundary pixel starts a run of this many plane pixels;
  // an edge needs this many image rows with one.
  int edge_run_px = 4;
  int edge_min_rows = 30;
  // Stable landmarks (sec. 3.3-3.4).
  double dense_tolerance_px = 1.0;     // |segment - dense disparity| of a true match
  double min_plane_fraction = 0.6;     // of a segment's pixels on the plane's valid disparities
  double edge_margin_m = 0.10;         // beyond 3 sigma of a boundary edge, along the plane
  double min_length_similarity = 0.8;  // Eq. (11)
  double plane_gate_sigma = 3.0;       // |Q(p, l)| of Eq. (12) within this many sigma
  int max_candidates = 256;            // segments examined per plane (preallocated)
  // The store.
  int capacity = 256;       // landmarks kept
  int history = 16;         // observations kept per landmark (a ring)
  double gate_chi2 = 9.21;  // re-observation of a stored landmark (2 dof, 99 %)

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

// --- The equations, with their Jacobians (tested against numerical differentiation) -------

// Head-frame position (forward, left) of a world point m seen from state x.
Eigen::Vector2d world_to_head(const MotionState& x, const Eigen::Vector2d& m,
                              const Eigen::Vector2d& head_offset_m);

// The inverse: world position of a head-frame point, and its Jacobian in the state (2x4).
Eigen::Vector2d head_to_world(const MotionState& x, const Eigen::Vector2d& p,
                              const Eigen::Vector2d& head_offset_m);
Eigen::Matrix<double, 2, 4> head_to_world_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& p,
                                                         const Eigen::Vector2d& head_offset_m);

// Eq. (4): i = J(x, m) = [x_l, x_r] of a world point (relative to the principal point).
Eigen::Vector2d project_point(const MotionState& x, const Eigen::Vector2d& m,
                              const CameraModel& camera, const Eigen::Vector2d& head_offset_m);
// dJ/dx (2x4) and dJ/dm (2x2) of Eq. (5).
Eigen::Matrix<double, 2, 4> project_point_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& m,
                                                         const CameraModel& camera,
                                                         const Eigen::Vector2d& head_offset_m);
Eigen::Matrix2d project_point_map_jacobian(const MotionState& x, const Eigen::Vector2d& m,
                                           const CameraModel& camera,
                                           const Eigen::Vector2d& head_offset_m);
// Eq. (5): Sigma_i = dJ/dx Sigma_x dJ/dx^T + dJ/dm Sigma_m dJ/dm^T.
Eigen::Matrix2d projection_covariance(const MotionState& x, const Eigen::Matrix4d& state_cov,
                                      const Eigen::Vector2d& m, const Eigen::Matrix2d& map_cov,
                                      const CameraModel& camera,
                                      const Eigen::Vector2d& head_offset_m);
// Eq. (8)-(9): D(x, m) = x_l - x_r and sigma_d^2 with sigma_nu^2 = 2 sigma_pixel^2.
double predicted_disparity(const MotionState& x, const Eigen::Vector2d& m,
                           const CameraModel& camera, const Eigen::Vector2d& head_offset_m);
double disparity_variance(const MotionState& x, const Eigen::Matrix4d& state_cov,
                          const Eigen::Vector2d& m, const Eigen::Matrix2d& map_cov,
                          const CameraModel& camera, const Eigen::Vector2d& head_offset_m,
                          double sigma_pixel);

// The point of the plane forward = a + b left seen at left-image position x_l (the left
// camera's ray met with the plane), and its Jacobian d[forward, left] / d[x_l, a, b].
Eigen::Vector2d plane_point_at_column(double xl_px, const Eigen::Vector2d& line,
                                      const CameraModel& camera);
Eigen::Matrix<double, 2, 3> plane_point_at_column_jacobian(double xl_px,
                                                           const Eigen::Vector2d& line,
                                                           const CameraModel& camera);

// Eq. (12): Q(p, l) = p_forward - (a + b p_left), and dQ/dp, dQ/dl.
double plane_residual(const Eigen::Vector2d& p, const Eigen::Vector2d& line);
Eigen::RowVector2d plane_residual_point_jacobian(const Eigen::Vector2d& p,
                                                 const Eigen::Vector2d& line);
Eigen::RowVector2d plane_residual_line_jacobian(const Eigen::Vector2d& p,
                                                const Eigen::Vector2d& line);

// Eq. (12)-(13) in a Kalman filter: the feature p ~ (p_mean, p_cov) constrained to the plane
// l ~ (line, line_cov). Returns false (estimate untouched) on non-finite input or a
// non-positive innovation variance.
struct PlaneConstrainedEstimate {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  double innovation = 0.0;           // -Q(p~, l~)
  double innovation_variance = 0.0;  // H Sigma_p H^T + dQ/dl Sigma_l dQ/dl^T
};
bool constrain_to_plane(const Eigen::Vector2d& p_mean, const Eigen::Matrix2d& p_cov,
                        const Eigen::Vector2d& line, const Eigen::Matrix2d& line_cov,
                        PlaneConstrainedEstimate& out);

// Eq. (14): p_xy = m_e + d_p / d_m (m_o - m_e), with d_p = |p_f - p_b| the landmark's distance
// from the observed boundary edge (head frame) and m_e, m_o the map's edge and other edge.
Eigen::Vector2d landmark_world_position(const Eigen::Vector2d& m_e, const Eigen::Vector2d& m_o,
                                        const Eigen::Vector2d& p_b, const Eigen::Vector2d& p_f);
// dM/dp_b, dM/dp_f, dM/dm_e, dM/dm_o.
struct LandmarkPositionJacobians {
  Eigen::Matrix2d d_pb, d_pf, d_me, d_mo;
};
LandmarkPositionJacobians landmark_world_position_jacobians(const Eigen::Vector2d& m_e,
                                                            const Eigen::Vector2d& m_o,
                                                            const Eigen::Vector2d& p_b,
                                                            const Eigen::Vector2d& p_f);

// --- Detection ----------------------------------------------------------------------------

enum class PlaneStatus : uint8_t {
  kOk,
  kBadInput,        // disparity image empty, wrong size or type; state not finite
  kBadPlane,        // a plane of zero width or non-finite edges / covariances
  kNotInView,       // no part of the plane in the image, or seen too obliquely
  kTooFewPixels,    // fewer valid disparities than min_plane_pixels
  kFitFailed,       // the line fit is degenerate or not finite
  kNoBoundaryEdge,  // neither boundary edge found in its search window
  kInterrupted,     // DisparityRegions::need said stop (a deadline): nothing detected
};
const char* to_string(PlaneStatus status);

struct EdgeDetection {
  bool in_view = false;  // predicted column inside the image and the edge usable (not a corner)
  bool found = false;    // sec. 3.2 succeeded
  double predicted_px = 0.0;                       // Eq. (4): left-image column (absolute)
  double predicted_sigma_px = 0.0;                 // Eq. (5)
  double window_lo_px = 0.0, window_hi_px = 0.0;   // Eq. (6)
  double column_px = 0.0;                          // detected left-image column (absolute)
  double sigma_px = 0.0;                           // its standard deviation
  int rows = 0;                                    // image rows that gave a boundary pixel
  double variance_px2 = 0.0;                       // the minimum variance of sec. 3.2
  Eigen::Vector2d head = Eigen::Vector2d::Zero();  // p_b, head frame
  Eigen::Matrix2d head_covariance = Eigen::Matrix2d::Zero();
  // Sec. 4.2: chi^2 of the detected edge, through the pose estimate, against the map's edge;
  // beyond LandmarkParams::gate_chi2 the edge is not taken (found = false).
  double map_chi2 = 0.0;
};

struct PlaneDetection {
  PlaneStatus status = PlaneStatus::kNotInView;
  int plane_index = -1;
  Eigen::Vector2d line = Eigen::Vector2d::Zero();  // l = [a b]: forward = a + b left, head frame
  Eigen::Matrix2d line_covariance = Eigen::Matrix2d::Zero();
  int pixels = 0;                     // sampled valid disparities used in the fit
  double rms_m = 0.0;                 // weighted RMS of the forward residuals of the fit, m
  int column_lo = 0, column_hi = -1;  // columns where the plane is predicted (left image)
  EdgeDetection edge[2];              // m1, m2
  int attentive = -1;                 // the edge landmarks are placed through (Eq. 14): 0, 1 or -1
};

enum class CandidateFate : uint8_t {
  kLandmark,
  kFalseMatch,    // disparity differs from the dense disparity (sec. 3.3)
  kOffPlane,      // not on the plane's valid disparities or beyond the Eq. (12) gate
  kNearEdge,      // within 3 sigma + margin of a boundary edge (sec. 3.4)
  kDissimilar,    // Eq. (11) below min_length_similarity
  kFilterFailed,  // the Kalman update failed (non-finite)
};

struct LandmarkCandidate {
  int match = -1;  // index into VerticalSegmentStereo::matches()
  CandidateFate fate = CandidateFate::kOffPlane;
  double column_px = 0.0;     // left-image column (absolute)
  double disparity_px = 0.0;  // of the segment match
  double dense_disparity_px = 0.0;
  double length_similarity = 0.0;
};

// A stable landmark of one pair.
struct ExtractedLandmark {
  int match = -1;
  int plane_index = -1;
  Eigen::Vector2d head_observed = Eigen::Vector2d::Zero();  // p~: stereo (Eq. 10)
  Eigen::Matrix2d head_observed_covariance = Eigen::Matrix2d::Zero();
  Eigen::Vector2d head = Eigen::Vector2d::Zero();  // p_f after the plane (Eq. 12-13)
  Eigen::Matrix2d head_covariance = Eigen::Matrix2d::Zero();
  Eigen::Vector2d world = Eigen::Vector2d::Zero();                   // Eq. (14)
  Eigen::Matrix2d world_covariance_rank1 = Eigen::Matrix2d::Zero();  // Eq. (15)
  Eigen::Matrix2d world_covariance = Eigen::Matrix2d::Zero();        // Eq. (15) + the map's edges
  double column_px = 0.0;  // right-image column (absolute) and disparity, for re-observation
  double disparity_px = 0.0;
  int length_px = 0;
};

struct LandmarkStats {
  int candidates = 0, landmarks = 0, false_match = 0, off_plane = 0, near_edge = 0, dissimilar = 0,
      filter_failed = 0, dropped_capacity = 0;
  int edge_rows_ambiguous = 0;  // rows whose window began inside the plane
  int edges_off_map = 0;        // edges found but not where the map has them (sec. 4.2)
};

// Where the dense disparity is computed on demand (LandmarkTracker: DenseDisparity regions of
// interest): the extractor asks for every region before it reads the disparity there.
class DisparityRegions {
 public:
  // Left-image pixels the extractor is about to read (inside the image, non-empty). false: the
  // work is to stop here (an anytime caller's deadline): the detection or extraction returns
  // at once with status kInterrupted, or no landmarks.
  virtual bool need(std::span<const DisparityRoi> regions) = 0;

 protected:
  ~DisparityRegions() = default;
};

class LandmarkExtractor {
 public:
  // stereo: camera, head offset, camera height, floor/ceiling limits, sigma_disparity_px.
  // Preallocates everything. Throws std::invalid_argument on bad params.
  LandmarkExtractor(const StereoParams& stereo, const LandmarkParams& params);

  // Sec. 3.1-3.2 for one reference plane: dense disparity (CV_16S, x16, left image, as
  // DenseDisparity gives), robot state with covariance. Never throws; does not allocate.
  const PlaneDetection& detect_plane(const cv::Mat& dense_disparity, const RobotState& state,
                                     const ReferencePlane& plane, int plane_index);
  // The same, with the disparity computed only where it is read: `regions` is asked first for
  // the plane's predicted columns in the rows where a pixel of the plane can lie between the
  // floor and ceiling limits (Eq. 8-9), then for the columns and rows of the fitted plane and
  // both edges' search windows (Eq. 6) with edge_run_px beside them. Same detection as with
  // the whole image's disparity; plane_mask() is then exact in the windows (and, after
  // extract, along the candidate segments) and elsewhere holds the line fit's sample lattice.
  const PlaneDetection& detect_plane(const cv::Mat& dense_disparity, const RobotState& state,
                                     const ReferencePlane& plane, int plane_index,
                                     DisparityRegions& regions);

  // detect_plane in its two pieces, for a caller that may stop between them (the anytime
  // LandmarkTracker): the columns predicted and the line fit (Eq. 4-10; false, with the status,
  // when that fails), then on the same plane and state the boundary edges (sec. 3.2), which
  // give the status. regions may be nullptr (the whole image's disparity).
  bool fit_plane(const cv::Mat& dense_disparity, const RobotState& state,
                 const ReferencePlane& plane, int plane_index, DisparityRegions* regions);
  const PlaneDetection& find_edges(const cv::Mat& dense_disparity, const RobotState& state,
                                   const ReferencePlane& plane, DisparityRegions* regions);

  // Sec. 3.3-4.2 on the last detected plane: the stable landmarks among the segment matches.
  // Returns how many. Nothing when the last detection was not kOk. Does not allocate.
  int extract(const cv::Mat& dense_disparity, const VerticalSegmentStereo& segments,
              const ReferencePlane& plane);
  // The same, asking `regions` first for the column and rows of every candidate segment
  // (neighbouring ones joined).
  int extract(const cv::Mat& dense_disparity, const VerticalSegmentStereo& segments,
              const ReferencePlane& plane, DisparityRegions& regions);

  const PlaneDetection& plane() const { return detection_; }
  const std::vector<LandmarkCandidate>& candidates() const { return candidates_; }
  const std::vector<ExtractedLandmark>& landmarks() const { return landmarks_; }
  const LandmarkStats& stats() const { return stats_; }
  // Per pixel of the left image: 1 where the last detect_plane found the plane's disparity.
  const cv::Mat& plane_mask() const { return mask_; }
  const LandmarkParams& params() const { return params_; }

 private:
  bool predict_columns(const RobotState& state, const ReferencePlane& plane);
  // Rows where a pixel of columns lo..hi can pass build_mask (disparity within tolerance of
  // the expected one, height between the limits); false when none.
  bool mask_rows(int lo, int hi, int& top, int& bottom) const;
  const PlaneDetection& detect(const cv::Mat& disparity, const RobotState& state,
                               const ReferencePlane& plane, int plane_index,
                               DisparityRegions* regions);
  int extract_candidates(const cv::Mat& disparity, const VerticalSegmentStereo& segments,
                         const ReferencePlane& plane, DisparityRegions* regions);
  bool fit_line(const cv::Mat& disparity, int pass);
  void build_mask(const cv::Mat& disparity);
  void build_mask_columns(const cv::Mat& disparity, int first, int last);
  void detect_edge(int k, const cv::Mat& disparity, const ReferencePlane& plane,
                   const RobotState& state);

  StereoParams stereo_;
  LandmarkParams params_;
  PlaneDetection detection_;
  std::vector<double> expected_d_;   // per left-image column: plane disparity (Eq. 8), 0 = none
  std::vector<double> tolerance_d_;  // per column: 3 sigma_d (Eq. 9)
  std::vector<double> boundary_;     // per row: the boundary pixel of the current edge
  cv::Mat mask_;                     // CV_8U
  std::vector<LandmarkCandidate> candidates_;
  std::vector<ExtractedLandmark> landmarks_;
  std::vector<DisparityRoi> segment_rois_;  // extract(): the candidate segments' pixels
  LandmarkStats stats_;
  double fit_scale_ = 1.0;  // sqrt(chi^2 / (n - 2)) of the last line fit
};

// How well a reference plane suits landmark extraction from `state`: 0 without a usable
// boundary edge in view, seen more obliquely than max_incidence_deg or beyond max_range_m;
// else the image columns it covers times the cosine of its incidence. No allocation.
double reference_plane_score(const ReferencePlane& plane, const RobotState& state,
                             const StereoParams& stereo, const LandmarkParams& params);
// The planes of positive score, best first, into `order` (at most its size and 64); returns
// how many. No allocation.
int rank_reference_planes(std::span<const ReferencePlane> planes, const RobotState& state,
                          const StereoParams& stereo, const LandmarkParams& params,
                          std::span<int> order);
// The best of them, -1 when none.
int choose_reference_plane(std::span<const ReferencePlane> planes, const RobotState& state,
                           const StereoParams& stereo, const LandmarkParams& params);

// --- The store ----------------------------------------------------------------------------

struct LandmarkObservation {
  int64_t timestamp_ns = 0;
  Eigen::Vector2d world = Eigen::Vector2d::Zero();
  Eigen::Matrix2d world_covariance = Eigen::Matrix2d::Zero();
  Eigen::Vector2d head = Eigen::Vector2d::Zero();
  double column_px = 0.0;
  double disparity_px = 0.0;
  int length_px = 0;
};

struct Landmark {
  uint32_t id = 0;  // 0 = free slot
  int plane_index = -1;
  Eigen::Vector2d world = Eigen::Vector2d::Zero();  // fused over its observations
  Eigen::Matrix2d world_covariance = Eigen::Matrix2d::Zero();
  int observations = 0;  // all, also those beyond the history ring
  int64_t first_seen_ns = 0, last_seen_ns = 0;
};

class LandmarkMap {
 public:
  // Preallocates capacity landmarks x history observations. Throws on bad params.
  explicit LandmarkMap(const LandmarkParams& params);

  // One pair's landmarks against the store (sec. 4.2: a landmark is kept with its history, so
  // a re-extraction of the same vertical line must find it): each pairs with the stored
  // landmark of its plane of the smallest chi^2 <= gate_chi2 (position, both covariances),
  // one to one, nearest pairs first, among those last seen before timestamp_ns (the landmarks
  // of one pair are distinct lines: never one stored landmark for two of them). Returns how
  // many paired; the pairing is associated(). Does not allocate.
  int associate(std::span<const ExtractedLandmark> pair, int64_t timestamp_ns);
  // Per landmark of the last associate(): the slot index it paired with, -1 for none.
  std::span<const int> associated() const {
    return std::span<const int>(association_).first(static_cast<size_t>(associated_count_));
  }
  // Stores the pair of the last associate() (the same landmarks): each paired one fused into
  // its stored landmark (Kalman), the others added; a fused landmark that then gates with
  // another stored landmark of its plane that was never seen in the same pair is the same line
  // stored twice, and the two are merged into the one with more observations (history and
  // counts joined). Fills ids (when not empty) with each landmark's id, 0 when the store is
  // full or the landmark not finite. With add_new false only the paired ones are stored (the
  // tracker re-observing without extracting, Moon et al. sec. 5). Returns how many were
  // stored. Does not allocate.
  int commit(std::span<const ExtractedLandmark> pair, int64_t timestamp_ns,
             std::span<uint32_t> ids = {}, bool add_new = true);
  // associate() + commit() of one landmark. Returns its id, 0 when the store is full or the
  // landmark is not finite.
  uint32_t observe(const ExtractedLandmark& landmark, int64_t timestamp_ns);

  std::span<const Landmark> slots() const { return slots_; }  // id 0 = free
  const Landmark* find(uint32_t id) const;
  // The landmark's kept observations, oldest first (copied into out; returns how many).
  int history(uint32_t id, std::span<LandmarkObservation> out) const;
  int size() const { return size_; }
  int dropped_full() const { return dropped_full_; }
  int fused() const { return fused_; }    // observations fused into a stored landmark
  int merged() const { return merged_; }  // stored duplicates merged into another
  void clear();

 private:
  double gate(const Landmark& s, const Eigen::Vector2d& world, const Eigen::Matrix2d& cov) const;
  bool seen_together(size_t a, size_t b) const;
  void merge_into(size_t keep, size_t gone);
  void record(size_t slot, const LandmarkObservation& o);

  LandmarkParams params_;
  std::vector<Landmark> slots_;
  std::vector<LandmarkObservation> ring_;     // capacity x history
  std::vector<LandmarkObservation> scratch_;  // 2 x history: joining two histories
  std::vector<int> association_;              // per landmark of a pair: slot, -1
  std::vector<double> chi2_;                  // per landmark of a pair: its best chi^2
  std::vector<uint8_t> claimed_;              // per slot: paired in this pair
  int associated_count_ = 0;
  uint32_t next_id_ = 1;
  int size_ = 0;
  int dropped_full_ = 0;
  int fused_ = 0;
  int merged_ = 0;
};

}  // namespace scooter::estimation
