// Behaviour of map integration (Kidono, Miura, Shirai 2002, Eq. 5-10), the grid index,
// deletion of missed points and the viewpoint history.
#include "estimation/object_map.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "estimation/viewpoint_history.hpp"
#include "tests/unit/estimation/synthetic_scene.hpp"

namespace scooter::estimation {
namespace {

MapParams small_params() {
  MapParams p;
  p.capacity = 1000;
  return p;
}

// An observation of single robot-frame points with isotropic sigma, no range profile.
StereoObservation points_at(std::initializer_list<Eigen::Vector2d> positions, double sigma) {
  StereoObservation obs;
  for (const auto& p : positions) {
    ObjectPoint op;
    op.position = p;
    op.covariance = Eigen::Matrix2d::Identity() * sigma * sigma;
    obs.points.push_back(op);
  }
  return obs;
}

MapPoint point(double x, double y, double sigma) {
  MapPoint p;
  p.position = {x, y};
  p.covariance = Eigen::Matrix2d::Identity() * sigma * sigma;
  return p;
}

PoseEstimate exact_pose(double x, double y, double theta) {
  PoseEstimate pose;
  pose.mean << x, y, theta;
  return pose;
}

TEST(MapIntegration, FusesObservationWithinThreeSigmaByMaximumLikelihood) {
  ObjectMap map(small_params());
  const auto id = map.insert(point(2.0, 0.0, 0.02));
  ASSERT_TRUE(id);
  // Observed 1.5 combined sigmas away (sigma_o = 0.01): inside the gate of Eq. (6).
  const auto stats = map.integrate(points_at({{2.0 + 0.0335, 0.0}}, 0.01), exact_pose(0, 0, 0));
  EXPECT_EQ(stats.fused, 1u);
  EXPECT_EQ(stats.added, 0u);
  ASSERT_EQ(map.size(), 1u);
  const MapPoint* m = map.find(*id);
  ASSERT_NE(m, nullptr);
  // Eq. (9-10) by hand: weights 1/0.02^2 and 1/0.01^2.
  const double wm = 1 / 4e-4, wo = 1 / 1e-4;
  EXPECT_NEAR(m->position.x(), (wm * 2.0 + wo * 2.0335) / (wm + wo), 1e-12);
  EXPECT_NEAR(m->covariance(0, 0), 1 / (wm + wo), 1e-15);
  EXPECT_NEAR(m->covariance(0, 1), 0.0, 1e-15);
  EXPECT_EQ(m->observations, 2u);
  ASSERT_EQ(map.last_seen().size(), 1u);
  EXPECT_EQ(map.last_seen()[0], *id);
}

TEST(MapIntegration, AddsObservationOutsideTheGate) {
  ObjectMap map(small_params());
  map.insert(point(2.0, 0.0, 0.02));
  // 3.2 combined sigmas: Mahalanobis distance 10.2 > 9.
  const auto stats =
      map.integrate(points_at({{2.0 + 3.2 * std::sqrt(5e-4), 0.0}}, 0.01), exact_pose(0, 0, 0));
  EXPECT_EQ(stats.fused, 0u);
  EXPECT_EQ(stats.added, 1u);
  EXPECT_EQ(map.size(), 2u);
}

TEST(MapIntegration, NearestInTheMahalanobisSenseWins) {
  ObjectMap map(small_params());
  // The uncertain point is nearer in metres, the certain one nearer in sigmas.
  MapPoint wide = point(2.05, 0.0, 0.05);
  const auto wide_id = map.insert(wide);
  const auto tight_id = map.insert(point(1.93, 0.0, 0.03));
  map.integrate(points_at({{2.0, 0.0}}, 0.01), exact_pose(0, 0, 0));
  // d^2 to wide: 0.05^2/(0.0026)=0.96; to tight: 0.07^2/0.001=4.9 -> wide wins.
  EXPECT_EQ(map.find(*wide_id)->observations, 2u);
  EXPECT_EQ(map.find(*tight_id)->observations, 1u);
}

TEST(MapIntegration, ObservationCovarianceIsRotatedAndCarriesThePoseUncertainty) {
  ObjectMap map(small_params());
  PoseEstimate pose = exact_pose(1.0, 1.0, std::numbers::pi / 2);
  pose.covariance.diagonal() << 1e-4, 4e-4, 1e-4;  // sigma_theta = 0.01 rad
  StereoObservation obs;
  ObjectPoint op;
  op.position = {3.0, 0.0};                       // 3 m ahead
  op.covariance.diagonal() << 0.05 * 0.05, 1e-6;  // along the ray in the robot frame
  obs.points.push_back(op);
  map.integrate(obs, pose);
  ASSERT_EQ(map.last_seen().size(), 1u);
  const MapPoint* m = map.find(map.last_seen()[0]);
  ASSERT_NE(m, nullptr);
  EXPECT_NEAR(m->position.x(), 1.0, 1e-12);
  EXPECT_NEAR(m->position.y(), 4.0, 1e-12);
  // Eq. (5): the ray is along world y now; heading error moves the point along -x by 3 m.
  EXPECT_NEAR(m->covariance(1, 1), 0.05 * 0.05 + 4e-4, 1e-12);
  EXPECT_NEAR(m->covariance(0, 0), 1e-6 + 1e-4 + 9.0 * 1e-4, 1e-12);
  EXPECT_NEAR(m->covariance(0, 1), 0.0, 1e-12);
}

TEST(MapIntegration, InterpolatesBetweenTwoBracketingPointsOnOneSurface) {
  ObjectMap map(small_params());
  map.insert(point(2.0, -0.1, 0.005));
  map.insert(point(2.0, 0.1, 0.005));
  // Far outside the gate of both, but on the segment between them (Fig. 4).
  const auto stats = map.integrate(points_at({{2.004, 0.02}}, 0.005), exact_pose(0, 0, 0));
  EXPECT_EQ(stats.interpolated, 1u);
  EXPECT_EQ(stats.added, 0u);
  ASSERT_EQ(map.size(), 3u);
  ASSERT_EQ(map.last_seen().size(), 1u);
  const MapPoint* m = map.find(map.last_seen()[0]);
  // omega = 0.6 (equal covariances): Eq. (7-8) x = (2.0, 0.02), Lambda = 0.52 sigma^2, then
  // Eq. (9-10) with the observation.
  const double s2 = 0.005 * 0.005;
  const double wi = 1 / (0.52 * s2), wo = 1 / s2;
  EXPECT_NEAR(m->position.x(), (wi * 2.0 + wo * 2.004) / (wi + wo), 1e-9);
  EXPECT_NEAR(m->position.y(), 0.02, 1e-9);
  EXPECT_NEAR(m->covariance(0, 0), 1 / (wi + wo), 1e-12);
}

TEST(MapIntegration, PointsOnOneSideOnlyDoNotInterpolate) {
  ObjectMap map(small_params());
  map.insert(point(2.0, 0.1, 0.005));
  map.insert(point(2.0, 0.2, 0.005));
  const auto stats = map.integrate(points_at({{2.0, 0.0}}, 0.005), exact_pose(0, 0, 0));
  EXPECT_EQ(stats.interpolated, 0u);
  EXPECT_EQ(stats.added, 1u);
}

TEST(MapIntegration, DropsAndCountsPointsWithNaNOrBadCovariance) {
  ObjectMap map(small_params());
  StereoObservation obs = points_at({{1.0, 0.0}, {2.0, 0.0}, {3.0, 0.0}}, 0.01);
  obs.points[0].position.x() = std::numeric_limits<double>::quiet_NaN();
  obs.points[1].covariance(1, 1) = -1e-4;
  const auto stats = map.integrate(obs, exact_pose(0, 0, 0));
  EXPECT_EQ(stats.dropped_invalid, 2u);
  EXPECT_EQ(stats.added, 1u);
  PoseEstimate bad = exact_pose(0, 0, 0);
  bad.mean.z() = std::numeric_limits<double>::infinity();
  const auto rejected = map.integrate(obs, bad);
  EXPECT_TRUE(rejected.rejected_pose);
  EXPECT_EQ(map.size(), 1u);
}

TEST(MapIntegration, StopsAtCapacityAndCountsTheRest) {
  MapParams p = small_params();
  p.capacity = 3;
  ObjectMap map(p);
  const auto stats =
      map.integrate(points_at({{1, 0}, {2, 0}, {3, 0}, {4, 0}, {5, 0}}, 0.01), exact_pose(0, 0, 0));
  EXPECT_EQ(stats.added, 3u);
  EXPECT_EQ(stats.dropped_full, 2u);
  EXPECT_EQ(map.size(), 3u);
  EXPECT_EQ(map.capacity(), 3u);
}

TEST(MapDeletion, DeletesAPointMissedByNConsecutiveObservationsThatShouldHaveSeenIt) {
  MapParams p = small_params();
  p.delete_after_misses = 3;
  ObjectMap map(p);
  const auto scene = testing::l_shaped_room();
  testing::CameraModel camera;
  const Eigen::Vector3d pose(1.0, 2.0, 0.0);  // looking along +x at the wall x = 6 .. 10
  // A false point 1 m ahead (should have been seen), one behind the wall at x = 6 (hidden),
  // one behind the robot (outside the field of view).
  const auto ghost = map.insert(point(2.0, 2.0, 0.01));
  const auto hidden = map.insert(point(6.5, 3.0, 0.01));
  const auto behind = map.insert(point(0.3, 2.0, 0.01));
  const StereoObservation obs = testing::observe(scene, pose, camera);
  for (int i = 0; i < 2; ++i) {
    map.integrate(obs, exact_pose(pose.x(), pose.y(), pose.z()));
    EXPECT_NE(map.find(*ghost), nullptr) << "deleted after " << i + 1 << " misses";
  }
  const auto stats = map.integrate(obs, exact_pose(pose.x(), pose.y(), pose.z()));
  EXPECT_EQ(stats.deleted, 1u);
  EXPECT_EQ(map.find(*ghost), nullptr);
  EXPECT_NE(map.find(*hidden), nullptr);
  EXPECT_NE(map.find(*behind), nullptr);
}

TEST(MapDeletion, AConfirmationResetsTheMissCount) {
  MapParams p = small_params();
  p.delete_after_misses = 2;
  ObjectMap map(p);
  const auto scene = testing::l_shaped_room();
  testing::CameraModel camera;
  const auto ghost = map.insert(point(2.0, 2.0, 0.01));
  const auto empty_view = testing::observe(scene, {1.0, 2.0, 0.0}, camera);
  StereoObservation confirming = empty_view;
  ObjectPoint op;
  op.position = Eigen::Vector2d(1.0, 0.0);  // robot frame: exactly the ghost
  op.covariance = Eigen::Matrix2d::Identity() * 1e-4;
  confirming.points.push_back(op);
  for (int i = 0; i < 5; ++i) {
    map.integrate(empty_view, exact_pose(1.0, 2.0, 0.0));
    map.integrate(confirming, exact_pose(1.0, 2.0, 0.0));
  }
  EXPECT_NE(map.find(*ghost), nullptr);
  map.integrate(empty_view, exact_pose(1.0, 2.0, 0.0));
  map.integrate(empty_view, exact_pose(1.0, 2.0, 0.0));
  EXPECT_EQ(map.find(*ghost), nullptr);
}

TEST(MapIndex, BoxQueryFindsExactlyThePointsABruteForceSearchFinds) {
  MapParams p;
  p.capacity = 5000;
  p.cell_size_m = 0.3;
  ObjectMap map(p);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coord(-20.0, 20.0);
  std::vector<PointId> ids;
  for (int i = 0; i < 4000; ++i) ids.push_back(*map.insert(point(coord(rng), coord(rng), 0.01)));
  for (int i = 0; i < 1000; ++i) map.erase(ids[static_cast<std::size_t>(i) * 4]);  // holes
  for (int i = 0; i < 500; ++i) map.insert(point(coord(rng), coord(rng), 0.01));   // reuse
  for (int q = 0; q < 30; ++q) {
    const Eigen::Vector2d lo(coord(rng), coord(rng));
    const Eigen::Vector2d hi = lo + Eigen::Vector2d(3.0, 2.0);
    std::set<uint32_t> expected, found;
    map.for_each([&](PointId id, const MapPoint& m) {
      if ((m.position.array() >= lo.array()).all() && (m.position.array() <= hi.array()).all())
        expected.insert(id.slot);
    });
    map.for_each_in_box(lo, hi, [&](PointId id, const MapPoint& m) {
      if ((m.position.array() >= lo.array()).all() && (m.position.array() <= hi.array()).all())
        found.insert(id.slot);
    });
    EXPECT_EQ(found, expected);
  }
  EXPECT_EQ(map.size(), 3500u);
}

TEST(MapIndex, ADeletedPointsIdNeverResolvesToTheSlotsNextPoint) {
  ObjectMap map(small_params());
  const auto first = map.insert(point(1.0, 1.0, 0.01));
  ASSERT_TRUE(map.erase(*first));
  const auto second = map.insert(point(5.0, 5.0, 0.01));
  EXPECT_EQ(second->slot, first->slot);
  EXPECT_EQ(map.find(*first), nullptr);
  EXPECT_NE(map.find(*second), nullptr);
  EXPECT_FALSE(map.erase(*first));
}

TEST(MapIntegration, MapOfAnLShapedRoomLiesOnItsWallsAndStaysCompact) {
  const auto scene = testing::l_shaped_room();
  testing::CameraModel camera;
  ObjectMap map(MapParams{});
  std::mt19937 rng(3);
  std::size_t observed = 0;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d pose(1.0 + 0.1 * i, 1.0 + 0.02 * i, 0.3 * std::sin(0.3 * i));
    auto obs = testing::observe(scene, pose, camera, &rng);
    observed += obs.points.size();
    PoseEstimate estimate = exact_pose(pose.x(), pose.y(), pose.z());
    estimate.covariance.diagonal() << 1e-6, 1e-6, 1e-7;
    map.integrate(obs, estimate);
  }
  double sum = 0.0;
  map.for_each(
      [&](PointId, const MapPoint& m) { sum += testing::distance_to_walls(scene, m.position); });
  const double mean_error = sum / static_cast<double>(map.size());
  EXPECT_LT(mean_error, 0.03);
  // Fusion keeps the map far smaller than the raw observations.
  EXPECT_LT(map.size(), observed / 4);
  EXPECT_GT(map.size(), 50u);
}

TEST(MapParamsCheck, RejectsAZeroCellSizeNamingIt) {
  MapParams p;
  p.cell_size_m = 0.0;
  try {
    ObjectMap map(p);
    FAIL() << "accepted cell_size_m 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("cell_size_m must be > 0"), std::string::npos);
  }
}

TEST(ViewpointHistory, RecordsPoseAndSeenPointsPerObservation) {
  ObjectMap map(small_params());
  ViewpointHistory history({});
  map.integrate(points_at({{1, 0}, {2, 0}}, 0.01), exact_pose(0, 0, 0));
  ASSERT_TRUE(history.add(100, exact_pose(0, 0, 0), 0.1, map.last_seen()));
  map.integrate(points_at({{2, 0}, {3, 0}}, 0.01), exact_pose(0, 0, 0));
  ASSERT_TRUE(history.add(200, exact_pose(0, 0, 0), -0.1, map.last_seen()));
  ASSERT_EQ(history.size(), 2u);
  EXPECT_EQ(history.seen(0).size(), 2u);
  ASSERT_EQ(history.seen(1).size(), 2u);
  EXPECT_EQ(history.seen(1)[0], history.seen(0)[1]);  // the fused point keeps its id
  EXPECT_EQ(history[1].timestamp_ns, 200);
  EXPECT_DOUBLE_EQ(history[1].pan_rad, -0.1);
}

TEST(ViewpointHistory, PruneDropsIdsOfDeletedPointsAndKeepsTheRest) {
  ObjectMap map(small_params());
  ViewpointHistory history({});
  map.integrate(points_at({{1, 0}, {2, 0}, {3, 0}}, 0.01), exact_pose(0, 0, 0));
  history.add(1, exact_pose(0, 0, 0), 0, map.last_seen());
  map.integrate(points_at({{3, 0}}, 0.01), exact_pose(0, 0, 0));
  history.add(2, exact_pose(0, 0, 0), 0, map.last_seen());
  const PointId gone = history.seen(0)[1];
  map.erase(gone);
  map.insert(point(9, 9, 0.01));  // reuses the slot with a new generation
  EXPECT_EQ(history.prune(map), 1u);
  ASSERT_EQ(history.seen(0).size(), 2u);
  ASSERT_EQ(history.seen(1).size(), 1u);
  for (std::size_t v = 0; v < history.size(); ++v) {
    for (PointId id : history.seen(v)) EXPECT_NE(map.find(id), nullptr);
  }
}

TEST(ViewpointHistory, RefusesAndCountsWhenFull) {
  ViewpointParams p;
  p.capacity = 2;
  p.id_capacity = 3;
  ViewpointHistory history(p);
  const std::vector<PointId> two = {{1, 1}, {2, 1}};
  EXPECT_TRUE(history.add(1, {}, 0, two));
  EXPECT_FALSE(history.add(2, {}, 0, two));  // ids full
  EXPECT_TRUE(history.add(3, {}, 0, std::span(two).first(1)));
  EXPECT_FALSE(history.add(4, {}, 0, {}));  // viewpoints full
  EXPECT_EQ(history.refused(), 2u);
  EXPECT_EQ(history.size(), 2u);
}

// Points found in one place stay tentative until another viewpoint confirms them.
TEST(MapVerification, ARealPointSeenFromHalfAMetreAwayIsVerified) {
  ObjectMap map(small_params());  // verify_baseline_m 0.5
  // A wall point at (3, 1) seen from three places along the x axis.
  for (double x : {0.0, 0.25, 0.6}) {
    map.integrate(points_at({{3.0 - x, 1.0}}, 0.01), exact_pose(x, 0, 0));
  }
  ASSERT_EQ(map.size(), 1u);
  bool tentative = true;
  map.for_each([&](PointId, const MapPoint& m) { tentative = m.tentative; });
  EXPECT_FALSE(tentative);
  EXPECT_EQ(map.prune_tentative(), 0u);
  EXPECT_EQ(map.size(), 1u);
}

TEST(MapVerification, AFalseMatchThatMovesWithTheCameraStaysTentativeAndIsPruned) {
  ObjectMap map(small_params());
  // A stereo ghost: always 1.0 m ahead of the camera, so it moves with the robot. Each
  // observation lies within the previous one's gate, but never where it was first found.
  IntegrationStats last;
  for (int i = 0; i <= 30; ++i) {
    const double x = 0.02 * i;
    last = map.integrate(points_at({{1.0, 0.5}}, 0.01), exact_pose(x, 0, 0));
  }
  EXPECT_EQ(last.verified, 0u);
  size_t tentative = 0;
  map.for_each([&](PointId, const MapPoint& m) { tentative += m.tentative ? 1 : 0; });
  EXPECT_EQ(tentative, map.size());
  EXPECT_EQ(map.prune_tentative(), tentative);
  EXPECT_EQ(map.size(), 0u);
}

TEST(MapVerification, ATentativePointIsDeletedByOneMissAVerifiedOneByN) {
  MapParams params = small_params();
  params.verify_baseline_m = 0.0;  // every point verified at once
  ObjectMap verified_map(params);
  params.verify_baseline_m = 0.5;
  ObjectMap tentative_map(params);
  StereoObservation found = points_at({{2.0, 0.0}}, 0.01);
  for (ObjectMap* map : {&verified_map, &tentative_map}) map->integrate(found, exact_pose(0, 0, 0));
  // Then the robot sees through it: an object at 4 m straight ahead, nothing at 2 m.
  StereoObservation through = points_at({{4.0, 0.0}}, 0.01);
  for (double b = -0.3; b <= 0.3; b += 0.01) {
    through.profile.bearing_rad.push_back(b);
    through.profile.range_m.push_back(4.0);
    through.profile.valid.push_back(true);
  }
  const auto first_v = verified_map.integrate(through, exact_pose(0, 0, 0));
  const auto first_t = tentative_map.integrate(through, exact_pose(0, 0, 0));
  EXPECT_EQ(first_t.deleted, 1u);
  EXPECT_EQ(first_v.deleted, 0u);
  uint32_t deleted = first_v.deleted;
  for (int i = 1; i < params.delete_after_misses; ++i)
    deleted += verified_map.integrate(through, exact_pose(0, 0, 0)).deleted;
  EXPECT_EQ(deleted, 1u);
}

TEST(MapIntegration, PointsBeyondTheIntegrationRangeAreSkippedAndCounted) {
  MapParams params = small_params();
  params.max_integration_range_m = 3.0;
  ObjectMap map(params);
  const auto stats = map.integrate(points_at({{2.0, 0.0}, {3.5, 0.0}}, 0.01), exact_pose(0, 0, 0));
  EXPECT_EQ(stats.added, 1u);
  EXPECT_EQ(stats.skipped_far, 1u);
  EXPECT_EQ(map.size(), 1u);
}

TEST(MapParamsCheck, BadVerificationAndRangeAreNamed) {
  MapParams p = small_params();
  p.verify_baseline_m = -1.0;
  EXPECT_THROW(
      {
        try {
          ObjectMap map(p);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("verify_baseline_m"), std::string::npos);
          throw;
        }
      },
      std::invalid_argument);
  p = small_params();
  p.max_integration_range_m = 0.0;
  EXPECT_THROW(ObjectMap map(p), std::invalid_argument);
}

}  // namespace
}  // namespace scooter::estimation
