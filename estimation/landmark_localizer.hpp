// Localization with the stable landmarks of Moon, Miura, Shirai (issue 9 item 6): each landmark
// re-observed in a later pair is an EKF measurement of the robot state, range from disparity
// and bearing from the image column (the head-frame point p_f of Eq. 12-13 in polar form, with
// its covariance), against the stored world position (Eq. 14-15, fused over its observations),
// gated by its Mahalanobis distance. The tracker runs the whole chain on one pair — dense
// disparity, vertical segments, reference plane, boundary edges, extraction, association,
// fusion, the store — allocation-free after construction (the dense disparity too: our SAD
// matcher).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <span>
#include <vector>

#include "estimation/dense_disparity.hpp"
#include "estimation/landmarks.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_params.hpp"
#include "estimation/vertical_segments.hpp"

namespace scooter::estimation {

// --- The measurement, with its Jacobians (tested against numerical differentiation) -------

// z = [range, bearing] of a head-frame point p = (forward, left): r = |p|, beta = atan2(l, f).
Eigen::Vector2d range_bearing(const Eigen::Vector2d& head);
Eigen::Matrix2d range_bearing_jacobian(const Eigen::Vector2d& head);
// d world_to_head / dx (2x4) and / dm (2x2).
Eigen::Matrix<double, 2, 4> world_to_head_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& m,
                                                         const Eigen::Vector2d& head_offset_m);
Eigen::Matrix2d world_to_head_map_jacobian(const MotionState& x);
// h(x, m) = range_bearing(world_to_head(x, m)) and its Jacobians.
Eigen::Vector2d predict_range_bearing(const MotionState& x, const Eigen::Vector2d& m,
                                      const Eigen::Vector2d& head_offset_m);
Eigen::Matrix<double, 2, 4> range_bearing_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& m,
                                                         const Eigen::Vector2d& head_offset_m);
Eigen::Matrix2d range_bearing_map_jacobian(const MotionState& x, const Eigen::Vector2d& m,
                                           const Eigen::Vector2d& head_offset_m);

struct LandmarkEkfUpdate {
  bool applied = false;
  bool gated = false;  // the innovation was beyond the gate (state untouched)
  double nis = 0.0;    // normalized innovation squared (2 dof)
};

// One EKF measurement update of `state` (mean and 4x4 covariance, Joseph form): the landmark
// at world m ~ (m, m_cov) observed at head-frame p ~ (p, p_cov). Not applied (state untouched)
// when the NIS exceeds gate_chi2 or anything is not finite / not positive definite.
LandmarkEkfUpdate apply_landmark_ekf(RobotState& state, const Eigen::Vector2d& m,
                                     const Eigen::Matrix2d& m_cov, const Eigen::Vector2d& p,
                                     const Eigen::Matrix2d& p_cov,
                                     const Eigen::Vector2d& head_offset_m, double gate_chi2);

// --- The tracker: one pair through the whole chain ----------------------------------------

struct LandmarkTrackerParams {
  LandmarkParams landmarks;
  DenseDisparityParams dense;
  double fuse_gate_chi2 = 13.82;  // NIS gate of a landmark measurement (2 dof, 99.9 %)
  int max_planes_tried = 3;       // best-ranked reference planes tried per pair
  // Measurements fused per pair: the landmarks of one pair share its boundary edge p_b and the
  // map's edges (Eq. 14), errors the EKF's independent updates would count once per landmark.
  int max_fused_per_pair = 5;
  // The dense disparity only where the extractor reads it (DisparityRegions: a tried plane's
  // columns in the rows its pixels can take, the edges' windows, the candidate segments),
  // computed as it asks; the same disparities there as the whole image's, so the same
  // landmarks. false: the whole image, once per pair.
  bool dense_roi = true;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

struct LandmarkTrackerStats {
  uint64_t pairs = 0;         // pairs processed
  uint64_t planes = 0;        // of those, with a reference plane detected
  uint64_t extracted = 0;     // stable landmarks extracted (all pairs)
  uint64_t reobserved = 0;    // of those, matched to a landmark stored from an earlier pair
  uint64_t used = 0;          // measurements that corrected the state
  uint64_t gated = 0;         // measurements beyond the NIS gate
  uint64_t fixes = 0;         // pairs in which at least one landmark corrected the state
  uint64_t extractions = 0;   // pairs whose new landmarks were added to the store (sec. 5)
  double nis_sum = 0.0;       // over the used measurements
  uint64_t dense_pixels = 0;  // dense disparity pixels matched (all pairs)
  // Anytime updates (a deadline): the times a pair's work stopped at the deadline with pieces
  // left, resumed in a later call; the re-observed landmarks of such a pair, stored but not
  // fused (their pose has moved on since the pair); pairs dropped unfinished (reset, or a new
  // pair begun over a pending one).
  uint64_t deferred = 0;
  uint64_t stale = 0;
  uint64_t abandoned = 0;
};

// The pieces of one pair's work, in the order they run (LandmarkTracker::update with a
// deadline): each starts only when the time left covers what that kind of piece has cost.
enum class LandmarkPiece : uint8_t {
  kSegments,  // vertical segments of both images and their matching
  kFit,       // one tried plane: its line fit (Eq. 10) with the dense disparity it reads
  kEdges,     // that plane's boundary edges (sec. 3.2) in their windows' disparity
  kExtract,   // stable landmarks on the detected plane (sec. 3.3-4.2), the segments' disparity
  kFuse,      // association, the EKF measurements, the store
};
inline constexpr int kLandmarkPieces = 5;
const char* to_string(LandmarkPiece piece);

enum class LandmarkProgress : uint8_t {
  kIdle,      // nothing to do (no plane in view, or no pending pair to resume)
  kDone,      // the pair's work is finished: last_used() and the last_* accessors are its result
  kDeferred,  // the deadline came first: the rest waits for resume() (pending())
};

class LandmarkTracker final : private DisparityRegions {
 public:
  // Preallocates everything. Throws std::invalid_argument on bad params.
  LandmarkTracker(const StereoParams& stereo, const VerticalSegmentParams& segments,
                  const LandmarkTrackerParams& params);

  // A new run: the store and the statistics are cleared. No allocation.
  void reset();

  // One rectified grey pair seen at pan_rad: the stable landmarks of the best reference plane
  // in view (preferred_plane first when it is in view); each one stored from an earlier pair
  // corrects `state` (EKF). With extract_new all then go into the store (new ones added: an
  // extraction of Moon et al. sec. 5), else only the re-observed ones are fused into theirs
  // (the landmarks in use are re-observed, none added). Returns how many corrected the state.
  // Never throws; no allocation.
  int update(const cv::Mat& left, const cv::Mat& right, double pan_rad, int64_t timestamp_ns,
             std::span<const ReferencePlane> planes, RobotState& state, bool extract_new = true,
             int preferred_plane = -1);
  // The same work in pieces (LandmarkPiece), up to `deadline` (the localize stage's, on the
  // loop's clock): a piece starts only when the time left covers the recent cost of its kind,
  // so the stage ends in time; what is left waits for resume() on a copy of the pair, with the
  // state of the pair for detection (Eq. 4-9). The re-observation comes first (the plane of the
  // landmarks in use, preferred_plane, is tried first and its landmarks fused before any other
  // plane is tried); a pair that finishes in a later call stores its landmarks (placed in the
  // world through the boundary edge, Eq. 14, without the pose) but fuses none into `state`,
  // which has moved on since (counted as stale). A pending pair is dropped (abandoned) by a new
  // update. Without a clock in the deadline it runs to the end: the result of update() above.
  // Never throws; no allocation.
  LandmarkProgress update(const cv::Mat& left, const cv::Mat& right, double pan_rad,
                          int64_t timestamp_ns, std::span<const ReferencePlane> planes,
                          RobotState& state, bool extract_new, int preferred_plane,
                          const SearchDeadline& deadline);
  // Goes on with the pending pair (the same planes as its update), up to `deadline`.
  LandmarkProgress resume(std::span<const ReferencePlane> planes, RobotState& state,
                          const SearchDeadline& deadline);
  bool pending() const { return job_.active; }
  // The state corrections of the last finished pair.
  int last_used() const { return last_used_; }
  // What each kind of piece has cost recently (ns on the deadline's clock; a slow piece counts
  // at once, faster ones bring it down by an eighth of the difference, and a piece refused for
  // lack of time lowers it by an eighth, so one slow outlier does not keep it out for long).
  int64_t piece_cost_ns(LandmarkPiece piece) const {
    return piece_cost_ns_[static_cast<size_t>(piece)];
  }
  // What each kind of piece took in the last call (update or resume), summed; 0 without a clock.
  int64_t last_piece_ns(LandmarkPiece piece) const {
    return last_piece_ns_[static_cast<size_t>(piece)];
  }
  // Of those, the time spent computing the dense disparity (all pieces).
  int64_t last_dense_ns() const { return last_dense_ns_; }

  const LandmarkTrackerStats& stats() const { return stats_; }
  const LandmarkMap& store() const { return store_; }
  const LandmarkExtractor& extractor() const { return extractor_; }
  // The reference plane of the last pair's landmarks (-1: none), and the boundary edge they
  // were placed through (Eq. 14; 0 = m1, 1 = m2, -1: none).
  int last_plane() const { return last_plane_; }
  int last_attentive_edge() const { return last_plane_ >= 0 ? extractor_.plane().attentive : -1; }
  // The landmarks the last pair extracted on last_plane() (before association).
  int last_extracted() const { return last_extracted_; }

 private:
  // DisparityRegions: computes what is not yet computed of the regions on this pair.
  bool need(std::span<const DisparityRoi> regions) override;
  void need_at_once(std::span<const DisparityRoi> regions);
  void need_in_bands(std::span<const DisparityRoi> regions);
  bool dense_band(const DisparityRoi& q);
  // Runs the pending pair's pieces while the deadline lets them.
  LandmarkProgress run(std::span<const ReferencePlane> planes, RobotState& state,
                       const SearchDeadline& deadline);
  void fuse(RobotState& state);

  // One pair's work in progress.
  struct Job {
    bool active = false;
    bool held = false;      // the pair was copied (it outlives the caller's images)
    bool deferred = false;  // stopped at a deadline at least once
    double pan_rad = 0.0;
    int64_t timestamp_ns = 0;
    bool extract_new = true;
    RobotState state;  // at the pair: what detection predicts from (Eq. 4-9)
    int order[8] = {};
    int tried = 0;
    int next = 0;  // the next plane of order to fit
    LandmarkPiece step = LandmarkPiece::kSegments;
    int detected = -1;  // the plane detected (index into planes)
    int extracted = 0;
  };

  StereoParams stereo_;
  LandmarkTrackerParams params_;
  const cv::Mat* left_ = nullptr;  // the pair of the running update()
  const cv::Mat* right_ = nullptr;
  DenseDisparity dense_;
  VerticalSegmentStereo segments_;
  LandmarkExtractor extractor_;
  LandmarkMap store_;
  LandmarkTrackerStats stats_;
  int last_plane_ = -1;
  int last_extracted_ = 0;
  int last_used_ = 0;
  Job job_;
  cv::Mat held_left_, held_right_;  // the pending pair's images (allocated in the constructor)
  int64_t piece_cost_ns_[kLandmarkPieces] = {};
  int64_t last_piece_ns_[kLandmarkPieces] = {};
  int64_t last_dense_ns_ = 0;
  const SearchDeadline* timer_ = nullptr;  // the running call's clock (need() times itself)
  bool aborted_ = false;          // need() stopped at the deadline: the piece is done again later
  double dense_ns_per_px_ = 0.0;  // the dense disparity's recent cost (dense_band)
  int64_t reserve_ns_ = 0;        // what the running piece needs besides its dense disparity
  struct LatticeDone {
    DisparityRoi roi;
    int next_row = 0;  // the first lattice row not yet computed
  };
  LatticeDone lattices_[4];  // of this pair
  size_t lattice_next_ = 0;
  // [u]: the rows computed of column u on this pair (one interval; empty: lo > hi).
  std::vector<int> computed_lo_, computed_hi_;
};

}  // namespace scooter::estimation
