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

// A fake clock for the anytime update: every reading moves it on by `tick`, so the tracker's
// own look at the time is what makes its work "take" time, the same on every run.
struct TickingClock {
  int64_t now_ns = 0;
  int64_t tick_ns = 100'000;
};
int64_t tick(const void* context) {
  auto* clock = const_cast<TickingClock*>(static_cast<const TickingClock*>(context));
  clock->now_ns += clock->tick_ns;
  return clock->now_ns;
}

void expect_same_store(const LandmarkMap& a, const LandmarkMap& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.slots().size(), b.slots().size());
  for (size_t i = 0; i < a.slots().size(); ++i) {
    EXPECT_EQ(a.slots()[i].id, b.slots()[i].id) << i;
    EXPECT_EQ(a.slots()[i].world, b.slots()[i].world) << i;
    EXPECT_EQ(a.slots()[i].world_covariance, b.slots()[i].world_covariance) << i;
    EXPECT_EQ(a.slots()[i].observations, b.slots()[i].observations) << i;
  }
}

// The anytime update (issue 9, Performance): with the localize stage's deadline the pair's work
// stops at it, is resumed call after call (one a cycle) on the tracker's copy of the pair, and
// ends with the very landmarks and store of the update without a deadline.
TEST(LandmarkTrackerDeadline, StopsAtTheDeadlineAndFinishesOverTheNextCallsWithTheSameResult) {
  const TrackerScene& t = tracker_scene();
  LandmarkTracker reference(t.stereo, VerticalSegmentParams{}, tracker_params(true));
  LandmarkTracker anytime(t.stereo, VerticalSegmentParams{}, tracker_params(true));
  RobotState state;
  state.covariance = Eigen::Vector4d(4e-3, 4e-3, 1e-5, 1e-6).asDiagonal();
  RobotState a = state, b = state;
  reference.update(t.pair.left, t.pair.right, 0.0, 1, t.planes, a);
  ASSERT_GT(reference.last_extracted(), 0);

  TickingClock clock;
  constexpr int64_t kBudgetNs = 1'500'000;  // 15 readings of the clock per call
  const auto deadline = [&] { return SearchDeadline{clock.now_ns + kBudgetNs, &tick, &clock}; };
  // The caller's images change before the next call (the next pair): the tracker kept its own.
  cv::Mat left = t.pair.left.clone(), right = t.pair.right.clone();
  LandmarkProgress p = anytime.update(left, right, 0.0, 1, t.planes, b, true, -1, deadline());
  EXPECT_EQ(p, LandmarkProgress::kDeferred);
  left.setTo(0);
  right.setTo(255);
  int calls = 1;
  int64_t worst_overrun_ns = 0;
  while (p == LandmarkProgress::kDeferred && calls < 500) {
    EXPECT_TRUE(anytime.pending());
    EXPECT_EQ(anytime.last_extracted(), 0);  // no result before the last piece
    const SearchDeadline d = deadline();
    p = anytime.resume(t.planes, b, d);
    worst_overrun_ns = std::max(worst_overrun_ns, clock.now_ns - d.at_ns);
    ++calls;
  }
  ASSERT_EQ(p, LandmarkProgress::kDone);
  EXPECT_FALSE(anytime.pending());
  EXPECT_GT(calls, 3);
  EXPECT_EQ(anytime.stats().deferred, static_cast<uint64_t>(calls - 1));
  // Pieces stop before the deadline, not some time after it: no call ran far past it.
  EXPECT_LT(worst_overrun_ns, kBudgetNs);
  EXPECT_EQ(anytime.last_plane(), reference.last_plane());
  EXPECT_EQ(anytime.last_attentive_edge(), reference.last_attentive_edge());
  ASSERT_EQ(anytime.extractor().landmarks().size(), reference.extractor().landmarks().size());
  for (size_t i = 0; i < reference.extractor().landmarks().size(); ++i) {
    EXPECT_EQ(anytime.extractor().landmarks()[i].world, reference.extractor().landmarks()[i].world);
    EXPECT_EQ(anytime.extractor().landmarks()[i].world_covariance,
              reference.extractor().landmarks()[i].world_covariance);
  }
  EXPECT_EQ(anytime.stats().extracted, reference.stats().extracted);
  EXPECT_EQ(anytime.stats().dense_pixels, reference.stats().dense_pixels);
  expect_same_store(anytime.store(), reference.store());
  EXPECT_EQ(b.mean, a.mean);  // nothing to re-observe in the first pair

  // A second pair with the estimate off to the side. Finished within one call it fuses as the
  // update without a deadline does; finished calls later, its landmarks are stored alike but
  // fuse nothing into a state that has moved on (stale).
  LandmarkTracker in_time(t.stereo, VerticalSegmentParams{}, tracker_params(true));
  RobotState c = state;
  in_time.update(t.pair.left, t.pair.right, 0.0, 1, t.planes, c);
  a.mean = b.mean = c.mean = MotionState(0.0, 0.05, 0.0, 0.0);
  a.covariance = b.covariance = c.covariance = state.covariance;
  const int used = reference.update(t.pair.left, t.pair.right, 0.0, 2, t.planes, a);
  ASSERT_GT(used, 0);
  TickingClock roomy;
  EXPECT_EQ(in_time.update(t.pair.left, t.pair.right, 0.0, 2, t.planes, c, true, -1,
                           SearchDeadline{1'000'000'000, &tick, &roomy}),
            LandmarkProgress::kDone);
  EXPECT_EQ(in_time.last_used(), used);
  EXPECT_EQ(c.mean, a.mean);
  EXPECT_EQ(c.covariance, a.covariance);
  EXPECT_EQ(in_time.stats().deferred, 0u);

  const RobotState before = b;
  p = anytime.update(t.pair.left, t.pair.right, 0.0, 2, t.planes, b, true, -1, deadline());
  for (int n = 0; p == LandmarkProgress::kDeferred && n < 500; ++n)
    p = anytime.resume(t.planes, b, deadline());
  ASSERT_EQ(p, LandmarkProgress::kDone);
  EXPECT_EQ(anytime.last_used(), 0);
  EXPECT_EQ(b.mean, before.mean);
  EXPECT_EQ(b.covariance, before.covariance);
  EXPECT_EQ(anytime.stats().stale, static_cast<uint64_t>(used));
  EXPECT_EQ(anytime.stats().used, 0u);
  expect_same_store(anytime.store(), reference.store());
}

TEST(LandmarkTrackerDeadline, ADeadlineAlreadyPastDefersEverythingAndANewPairDropsThePending) {
  const TrackerScene& t = tracker_scene();
  LandmarkTracker tracker(t.stereo, VerticalSegmentParams{}, tracker_params(true));
  RobotState state;
  state.covariance = Eigen::Vector4d(4e-3, 4e-3, 1e-5, 1e-6).asDiagonal();
  TickingClock clock;
  clock.now_ns = 10'000'000;
  const SearchDeadline past{5'000'000, &tick, &clock};
  EXPECT_EQ(tracker.update(t.pair.left, t.pair.right, 0.0, 1, t.planes, state, true, -1, past),
            LandmarkProgress::kDeferred);
  EXPECT_TRUE(tracker.pending());
  EXPECT_EQ(tracker.last_piece_ns(LandmarkPiece::kSegments), 0);  // not even the segments ran
  EXPECT_EQ(tracker.resume(t.planes, state, past), LandmarkProgress::kDeferred);
  EXPECT_EQ(tracker.stats().deferred, 2u);
  EXPECT_EQ(tracker.stats().pairs, 1u);
  // A new pair over the pending one: that one is dropped (counted), the new one runs.
  EXPECT_EQ(tracker.update(t.pair.left, t.pair.right, 0.0, 2, t.planes, state, true, -1,
                           SearchDeadline{}),
            LandmarkProgress::kDone);
  EXPECT_EQ(tracker.stats().abandoned, 1u);
  EXPECT_GT(tracker.last_extracted(), 0);
  EXPECT_EQ(tracker.resume(t.planes, state, past), LandmarkProgress::kIdle);
}

}  // namespace
}  // namespace scooter::estimation
