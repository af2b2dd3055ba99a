// Landmark measurements of the robot state (issue 9 item 6): the range-bearing model and its
// Jacobians, the EKF update with its gate, refused input, and the tracker's parameter checks.
#include "estimation/landmark_localizer.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/unit/estimation/partition_scene.hpp"

namespace scooter::estimation {
namespace {

const Eigen::Vector2d kOffset(-0.2, 0.05);

TEST(LandmarkMeasurement, RangeBearingOfAHeadPoint) {
  const Eigen::Vector2d z = range_bearing({3.0, 4.0});
  EXPECT_NEAR(z(0), 5.0, 1e-12);
  EXPECT_NEAR(z(1), std::atan2(4.0, 3.0), 1e-12);
}

TEST(LandmarkMeasurement, JacobiansMatchNumericalDifferentiation) {
  const MotionState x(1.0, -0.5, 0.3, -0.4);
  const Eigen::Vector2d m(4.0, 1.5);
  const double h = 1e-6;
  const Eigen::Matrix<double, 2, 4> js = range_bearing_state_jacobian(x, m, kOffset);
  const Eigen::Matrix<double, 2, 4> jh = world_to_head_state_jacobian(x, m, kOffset);
  for (int i = 0; i < 4; ++i) {
    MotionState xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    const Eigen::Vector2d num =
        (predict_range_bearing(xp, m, kOffset) - predict_range_bearing(xm, m, kOffset)) / (2 * h);
    EXPECT_NEAR((js.col(i) - num).norm(), 0.0, 1e-6) << "state column " << i;
    const Eigen::Vector2d num_h =
        (world_to_head(xp, m, kOffset) - world_to_head(xm, m, kOffset)) / (2 * h);
    EXPECT_NEAR((jh.col(i) - num_h).norm(), 0.0, 1e-6) << "head column " << i;
  }
  const Eigen::Matrix2d jm = range_bearing_map_jacobian(x, m, kOffset);
  for (int i = 0; i < 2; ++i) {
    Eigen::Vector2d mp = m, mm = m;
    mp(i) += h;
    mm(i) -= h;
    const Eigen::Vector2d num =
        (predict_range_bearing(x, mp, kOffset) - predict_range_bearing(x, mm, kOffset)) / (2 * h);
    EXPECT_NEAR((jm.col(i) - num).norm(), 0.0, 1e-6) << "map column " << i;
  }
}

RobotState offset_state(const MotionState& truth) {
  RobotState s;
  s.mean = truth + MotionState(0.08, -0.06, 0.02, 0.0);
  s.covariance = Eigen::Vector4d(0.01, 0.01, 1e-3, 1e-6).asDiagonal();
  return s;
}

TEST(LandmarkEkf, TwoLandmarksPullThePoseTowardsTheTruthAndShrinkItsCovariance) {
  const MotionState truth(2.0, 1.0, 0.1, 0.2);
  RobotState s = offset_state(truth);
  const double before = (s.mean - truth).head<2>().norm();
  const double trace_before = s.covariance.topLeftCorner<2, 2>().trace();
  const Eigen::Matrix2d p_cov = Eigen::Vector2d(4e-4, 1e-4).asDiagonal();
  const Eigen::Matrix2d m_cov = 1e-4 * Eigen::Matrix2d::Identity();
  for (const Eigen::Vector2d& m : {Eigen::Vector2d(6.0, 3.0), Eigen::Vector2d(5.0, -0.5)}) {
    const Eigen::Vector2d p = world_to_head(truth, m, kOffset);
    const LandmarkEkfUpdate u = apply_landmark_ekf(s, m, m_cov, p, p_cov, kOffset, 13.82);
    EXPECT_TRUE(u.applied);
    EXPECT_FALSE(u.gated);
    EXPECT_GT(u.nis, 0.0);
  }
  EXPECT_LT((s.mean - truth).head<2>().norm(), 0.4 * before);
  const double trace_after = s.covariance.topLeftCorner<2, 2>().trace();
  EXPECT_LT(trace_after, 0.5 * trace_before);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(s.covariance);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
}

TEST(LandmarkEkf, AnOutlierBeyondTheGateLeavesTheStateAlone) {
  const MotionState truth(2.0, 1.0, 0.1, 0.2);
  RobotState s = offset_state(truth);
  const RobotState copy = s;
  const Eigen::Vector2d m(6.0, 3.0);
  const Eigen::Vector2d p = world_to_head(truth, m, kOffset) + Eigen::Vector2d(1.0, 0.8);
  const LandmarkEkfUpdate u =
      apply_landmark_ekf(s, m, 1e-4 * Eigen::Matrix2d::Identity(), p,
                         1e-4 * Eigen::Matrix2d::Identity(), kOffset, 13.82);
  EXPECT_FALSE(u.applied);
  EXPECT_TRUE(u.gated);
  EXPECT_GT(u.nis, 13.82);
  EXPECT_EQ(s.mean, copy.mean);
  EXPECT_EQ(s.covariance, copy.covariance);
}

TEST(LandmarkEkf, NonFiniteOrDegenerateInputIsRefused) {
  const MotionState truth(2.0, 1.0, 0.1, 0.2);
  const Eigen::Vector2d m(6.0, 3.0);
  const Eigen::Vector2d p = world_to_head(truth, m, kOffset);
  const Eigen::Matrix2d c = 1e-4 * Eigen::Matrix2d::Identity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  RobotState s = offset_state(truth);
  const RobotState copy = s;
  EXPECT_FALSE(apply_landmark_ekf(s, Eigen::Vector2d(nan, 0), c, p, c, kOffset, 13.82).applied);
  EXPECT_FALSE(apply_landmark_ekf(s, m, c, Eigen::Vector2d(0, nan), c, kOffset, 13.82).applied);
  EXPECT_FALSE(apply_landmark_ekf(s, m, c, p, Eigen::Matrix2d::Zero(), kOffset, 13.82).applied);
  EXPECT_FALSE(apply_landmark_ekf(s, m, c, Eigen::Vector2d::Zero(), c, kOffset, 13.82).applied);
  RobotState bad = s;
  bad.covariance(0, 0) = nan;
  EXPECT_FALSE(apply_landmark_ekf(bad, m, c, p, c, kOffset, 13.82).applied);
  EXPECT_EQ(s.mean, copy.mean);
  EXPECT_EQ(s.covariance, copy.covariance);
}

std::string error_of(const LandmarkTrackerParams& p) {
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return {};
}

TEST(LandmarkTrackerParamsValidation, NamesTheBadFieldAndTheExpectedRange) {
  EXPECT_EQ(error_of(LandmarkTrackerParams{}), "");
  LandmarkTrackerParams p;
  p.fuse_gate_chi2 = 0.0;
  EXPECT_NE(error_of(p).find("fuse_gate_chi2 = 0: expected (0, 1000]"), std::string::npos)
      << error_of(p);
  p = LandmarkTrackerParams{};
  p.max_planes_tried = 9;
  EXPECT_NE(error_of(p).find("max_planes_tried = 9: expected 1..8"), std::string::npos);
  p = LandmarkTrackerParams{};
  p.max_fused_per_pair = 0;
  EXPECT_NE(error_of(p).find("max_fused_per_pair = 0: expected 1..10000"), std::string::npos);
  p = LandmarkTrackerParams{};
  p.dense.block_size = 21;
  EXPECT_NE(error_of(p).find("dense.block_size = 21"), std::string::npos);
  p = LandmarkTrackerParams{};
  p.landmarks.capacity = 0;
  EXPECT_NE(error_of(p).find("capacity"), std::string::npos);
}

// --- The tracker on a rendered partition ------------------------------------------------------

struct TrackerScene {
  StereoParams stereo;
  testing::RenderedPair pair;
  std::vector<ReferencePlane> planes;
};

// The shared rendered partition (partition_scene.hpp) with two reference planes: the partition,
// and the wall behind it as a second, farther one.
const TrackerScene& tracker_scene() {
  static const TrackerScene scene = [] {
    testing::RenderedPartition r = testing::render_partition();
    TrackerScene t;
    t.stereo = r.stereo;
    t.pair = r.pair;
    t.planes.resize(2);
    t.planes[0] = r.plane;
    t.planes[1] = r.plane;
    t.planes[1].m1.position = {6.0, 4.0};
    t.planes[1].m2.position = {6.0, -4.0};
    return t;
  }();
  return scene;
}

LandmarkTrackerParams tracker_params(bool roi) {
  LandmarkTrackerParams params;
  params.landmarks = testing::partition_landmark_params();
  params.dense = testing::partition_dense_params();
  params.dense_roi = roi;
  return params;
}

TEST(LandmarkTracker, TheDisparityOfTheTriedPlanesOnlyGivesTheWholeImagesLandmarks) {
  const TrackerScene& t = tracker_scene();
  LandmarkTracker full(t.stereo, VerticalSegmentParams{}, tracker_params(false));
  LandmarkTracker roi(t.stereo, VerticalSegmentParams{}, tracker_params(true));
  // The pair from the true pose and from estimates off to the side and turned (the predicted
  // columns move with them), each state given to both trackers.
  const MotionState poses[] = {MotionState(0.0, 0.0, 0.0, 0.0), MotionState(0.0, 0.05, 0.0, 0.0),
                               MotionState(0.02, -0.04, 0.01, 0.0),
                               MotionState(0.0, 0.0, 0.0, 0.02)};
  int64_t t_ns = 0;
  for (const MotionState& x : poses) {
    RobotState a;
    a.mean = x;
    a.covariance = Eigen::Vector4d(4e-3, 4e-3, 1e-5, 1e-6).asDiagonal();
    RobotState b = a;
    t_ns += 50'000'000;
    EXPECT_EQ(full.update(t.pair.left, t.pair.right, 0.0, t_ns, t.planes, a),
              roi.update(t.pair.left, t.pair.right, 0.0, t_ns, t.planes, b));
    EXPECT_EQ(full.last_plane(), roi.last_plane());
    EXPECT_EQ(a.mean, b.mean);
    EXPECT_EQ(a.covariance, b.covariance);
    ASSERT_EQ(full.extractor().landmarks().size(), roi.extractor().landmarks().size());
    for (size_t i = 0; i < full.extractor().landmarks().size(); ++i) {
      EXPECT_EQ(full.extractor().landmarks()[i].world, roi.extractor().landmarks()[i].world);
      EXPECT_EQ(full.extractor().landmarks()[i].world_covariance,
                roi.extractor().landmarks()[i].world_covariance);
    }
  }
  EXPECT_EQ(full.last_plane(), 0);
  EXPECT_GT(full.stats().extracted, 0u);
  EXPECT_EQ(full.stats().extracted, roi.stats().extracted);
  EXPECT_EQ(full.stats().used, roi.stats().used);
  EXPECT_GT(full.stats().used, 0u);
  EXPECT_EQ(full.store().size(), roi.store().size());
  // The partition covers about 100 of 320 columns: the ROI is well under the whole image.
  // The whole image: every pixel with its window and all 48 disparities inside, 4 pairs.
  EXPECT_EQ(full.stats().dense_pixels, 4u * (320 - 47 - 14) * (240 - 14));
  EXPECT_LT(roi.stats().dense_pixels, full.stats().dense_pixels / 2);
}

TEST(LandmarkTracker, ReExtractedLandmarksFuseIntoTheirStoredOnesOneToOne) {
  // The same view four times (the scooter standing): every landmark of a later pair is the same
  // line as one stored from the first, so the store keeps the first pair's landmarks, each with
  // four observations, and adds none.
  const TrackerScene& t = tracker_scene();
  LandmarkTracker tracker(t.stereo, VerticalSegmentParams{}, tracker_params(true));
  RobotState state;
  state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  tracker.update(t.pair.left, t.pair.right, 0.0, 1, t.planes, state);
  const int first = tracker.store().size();
  ASSERT_GE(first, 2);
  ASSERT_EQ(static_cast<size_t>(first), tracker.extractor().landmarks().size());
  for (int i = 2; i <= 4; ++i) {
    state.mean.setZero();
    state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
    tracker.update(t.pair.left, t.pair.right, 0.0, i, t.planes, state);
  }
  EXPECT_EQ(tracker.store().size(), first);
  EXPECT_EQ(tracker.store().fused(), 3 * first);
  EXPECT_EQ(tracker.store().merged(), 0);
  // As EKF measurements at most max_fused_per_pair a pair (the tracker stops looking there).
  const int per_pair = std::min(first, tracker_params(true).max_fused_per_pair);
  EXPECT_EQ(tracker.stats().reobserved, static_cast<uint64_t>(3 * per_pair));
  for (const Landmark& l : tracker.store().slots()) {
    if (l.id == 0) continue;
    EXPECT_EQ(l.observations, 4) << "landmark " << l.id;
    EXPECT_EQ(l.first_seen_ns, 1);
    EXPECT_EQ(l.last_seen_ns, 4);
  }
}

}  // namespace
}  // namespace scooter::estimation
