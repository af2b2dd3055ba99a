// The interpolated visual map and its EKF with numbers: the adaptive gate (003 Eq. 4), the
// Delaunay interpolant (empty circumcircles, exact on affine data, extrapolation limit), the
// cross-validation covariance, the predicted observation and its Jacobian against numerical
// differentiation, the update on a synthetic scene of exactly projected squares (correction,
// gating of a gross mismatch, deadline), the map update rule and bad input.
#include "estimation/visual_map_filter.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>

#include "rt/clock.hpp"
#include "tests/unit/estimation/visual_map_filter_scene.hpp"

namespace scooter::estimation {
namespace {

using test::BlobScene;

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::vector<Eigen::Vector2d> random_points(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d(0.0, 2.0);
  std::vector<Eigen::Vector2d> p;
  for (int i = 0; i < n; ++i) p.emplace_back(d(rng), d(rng));
  return p;
}

TEST(AdaptiveGate, IsTheBaseUnlessTheValuesSpreadWider) {
  const double tight[] = {0.5, 0.7, 0.6, 0.4};
  EXPECT_DOUBLE_EQ(adaptive_gate(tight, 4, 3.0), 3.0);
  // mean 4, population sigma 2 (values 2 and 6): g = 4 + 2 * 2 = 8.
  const double wide[] = {2.0, 6.0, 2.0, 6.0};
  EXPECT_NEAR(adaptive_gate(wide, 4, 3.0), 8.0, 1e-12);
  EXPECT_DOUBLE_EQ(adaptive_gate(nullptr, 0, 2.5), 2.5);
}

TEST(LandmarkInterpolant, FacesAreDelaunayTheirCircumcirclesEmpty) {
  const std::vector<Eigen::Vector2d> p = random_points(60, 4);
  const std::vector<Eigen::Vector2d> uv(p.size(), Eigen::Vector2d::Zero());
  LandmarkInterpolant li;
  li.rebuild(p, uv, 1.0);
  // 2n - 2 - h faces for n points with h on the hull, fewer slivers left out.
  EXPECT_GT(li.faces().size(), 60u);
  for (const auto& f : li.faces()) {
    const Eigen::Vector2d a = p[f.vertex[0]], b = p[f.vertex[1]], c = p[f.vertex[2]];
    const double d =
        2.0 * (a.x() * (b.y() - c.y()) + b.x() * (c.y() - a.y()) + c.x() * (a.y() - b.y()));
    const Eigen::Vector2d centre(
        (a.squaredNorm() * (b.y() - c.y()) + b.squaredNorm() * (c.y() - a.y()) +
         c.squaredNorm() * (a.y() - b.y())) /
            d,
        (a.squaredNorm() * (c.x() - b.x()) + b.squaredNorm() * (a.x() - c.x()) +
         c.squaredNorm() * (b.x() - a.x())) /
            d);
    const double r = (a - centre).norm();
    for (size_t k = 0; k < p.size(); ++k) {
      EXPECT_GE((p[k] - centre).norm(), r * (1.0 - 1e-4))
          << "point " << k << " inside the circumcircle of a face";
    }
  }
}

TEST(LandmarkInterpolant, IsExactOnAffineDataInsideAndOnTheNearestFacesPlaneOutside) {
  const std::vector<Eigen::Vector2d> p = random_points(40, 9);
  Eigen::Matrix2d a;
  a << 30.0, -12.0, 5.0, 44.0;
  const Eigen::Vector2d b(100.0, 50.0);
  std::vector<Eigen::Vector2d> uv;
  for (const auto& q : p) uv.push_back(a * q + b);
  LandmarkInterpolant li;
  li.rebuild(p, uv, 0.5);
  for (const Eigen::Vector2d& q : {Eigen::Vector2d(1.0, 1.0), Eigen::Vector2d(0.7, 1.3)}) {
    const auto v = li.evaluate(q, 0.0);
    ASSERT_TRUE(v.has_value());
    EXPECT_DOUBLE_EQ(v->distance_m, 0.0);
    EXPECT_LT((v->uv - (a * q + b)).norm(), 1e-9);
    EXPECT_LT((v->gradient - a).norm(), 1e-9);
  }
  // Just outside the hull: the nearest face's plane, which for affine data is the same plane.
  const Eigen::Vector2d out(2.15, 1.0);
  EXPECT_FALSE(li.evaluate(out, 0.05).has_value());
  const auto v = li.evaluate(out, 0.5);
  ASSERT_TRUE(v.has_value());
  EXPECT_GT(v->distance_m, 0.0);
  EXPECT_LT((v->uv - (a * out + b)).norm(), 1e-9);
  // Affine data are predicted exactly by their neighbours: R is the floor alone.
  EXPECT_GT(li.cross_validated(), 20);
  EXPECT_LT((li.covariance() - 0.25 * Eigen::Matrix2d::Identity()).norm(), 1e-9);
}

TEST(LandmarkInterpolant, CrossValidationGrowsWithNoiseAndWithAMismatch) {
  const std::vector<Eigen::Vector2d> p = random_points(50, 2);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 2.0);
  std::vector<Eigen::Vector2d> uv;
  for (const auto& q : p)
    uv.push_back(Eigen::Vector2d(40.0 * q.x() + noise(rng), 100.0 + noise(rng)));
  LandmarkInterpolant li;
  li.rebuild(p, uv, 0.1);
  const double noisy = li.covariance().trace();
  // Leave-one-out errors of 2 px noise are at least the noise (the fit adds its own).
  EXPECT_GT(noisy, 2.0 * 4.0);
  EXPECT_LT(noisy, 2.0 * 4.0 * 6.0);
  uv[10] += Eigen::Vector2d(60.0, 0.0);  // one mismatched observation
  li.rebuild(p, uv, 0.1);
  EXPECT_GT(li.covariance()(0, 0), li.covariance()(1, 1) * 5.0);
  EXPECT_GT(li.covariance().trace(), noisy * 5.0);
}

TEST(LandmarkInterpolant, HasNoFacesForCollinearOrTooFewPoints) {
  LandmarkInterpolant li;
  std::vector<Eigen::Vector2d> line = {{0, 0}, {0.2, 0}, {0.4, 0}, {0.6, 0}};
  li.rebuild(line, std::vector<Eigen::Vector2d>(4, Eigen::Vector2d(1, 1)), 1.0);
  EXPECT_TRUE(li.faces().empty());
  EXPECT_FALSE(li.evaluate({0.3, 0.0}, 1.0).has_value());
  li.rebuild({{0, 0}, {1, 0}}, {{0, 0}, {1, 1}}, 1.0);
  EXPECT_TRUE(li.faces().empty());
  EXPECT_NE(message_of([&] {
              li.rebuild(line, {{0, 0}}, 1.0);
            }).find("4 positions with 1"),
            std::string::npos);
}

TEST(VisualMapFilterParams, RefusesBadValuesNamingThem) {
  VisualMapFilterParams p = BlobScene::params();
  p.gate_base = 0.0;
  EXPECT_NE(message_of([&] { p.validate(); }).find("gate_base = 0"), std::string::npos);
  p = BlobScene::params();
  p.min_observations = 2;
  EXPECT_NE(message_of([&] { p.validate(); }).find("min_observations = 2"), std::string::npos);
  p = BlobScene::params();
  p.new_image_distance_m = -1.0;
  EXPECT_NE(message_of([&] { p.validate(); }).find("new_image_distance_m"), std::string::npos);
  p = BlobScene::params();
  p.merge_distance_m = 1e-4;
  EXPECT_NE(message_of([&] { p.validate(); }).find("merge_distance_m"), std::string::npos);
  p = BlobScene::params();
  p.observation_correlation = 1.5;
  EXPECT_NE(message_of([&] { p.validate(); }).find("observation_correlation = 1.5"),
            std::string::npos);
}

class FilterOnBlobs : public ::testing::Test {
 protected:
  BlobScene scene;
  PoseEstimate start() const {
    PoseEstimate s;
    s.mean = Eigen::Vector3d(0.5, 0.0, 0.0);
    s.covariance = Eigen::Vector3d(0.04, 0.04, 0.01).asDiagonal();
    return s;
  }
};

TEST_F(FilterOnBlobs, LearnsLandmarksWhosePredictionFollowsTheProjection) {
  VisualMapFilter f = scene.trained(start());
  EXPECT_EQ(f.images(), 37);  // the 6 x 6 grid and the centre it starts from
  ASSERT_GE(f.usable_landmarks(), 6);
  // Within a few pixels (the squares are drawn at whole pixels, the candidates jitter).
  // At a pose between the grid poses, turned 0.1 rad from the map heading by the body and back
  // by half of it with the pan: every usable landmark predicts a scene point's projection.
  const Eigen::Vector3d pose(0.47, 0.13, 0.1);
  const double pan = -0.05;
  const Eigen::Vector2d cam = f.camera_position(pose);
  int checked = 0;
  for (int l = 0; l < static_cast<int>(f.landmarks().size()); ++l) {
    const auto p = f.predict_observation(l, pose, pan);
    if (!p) continue;
    double nearest = 1e9;
    for (size_t k = 0; k < scene.points.size(); ++k)
      nearest = std::min(nearest, (scene.project(k, cam, pose.z() + pan) - p->uv).norm());
    EXPECT_LT(nearest, 4.0) << "landmark " << l;
    ++checked;
  }
  EXPECT_GE(checked, 6);
  // With the camera turned 2.5 rad from the map heading no landmark is predicted (no ray
  // through the image plane), rather than a non-finite position.
  for (int l = 0; l < static_cast<int>(f.landmarks().size()); ++l) {
    EXPECT_FALSE(f.predict_observation(l, pose, 2.5 - pose.z()).has_value()) << "landmark " << l;
  }
}

TEST_F(FilterOnBlobs, JacobianMatchesNumericalDifferentiation) {
  VisualMapFilter f = scene.trained(start());
  const Eigen::Vector3d pose(0.43, 0.07, 0.08);
  const double pan = 0.03;
  int checked = 0;
  for (int l = 0; l < static_cast<int>(f.landmarks().size()); ++l) {
    const auto p = f.predict_observation(l, pose, pan);
    if (!p) continue;
    Eigen::Matrix<double, 2, 3> numeric;
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6;
      Eigen::Vector3d a = pose, b = pose;
      a[k] += h;
      b[k] -= h;
      const auto pa = f.predict_observation(l, a, pan);
      const auto pb = f.predict_observation(l, b, pan);
      ASSERT_TRUE(pa && pb);
      numeric.col(k) = (pa->uv - pb->uv) / (2.0 * h);
    }
    EXPECT_LT((numeric - p->jacobian).norm(), 1e-3 * (1.0 + p->jacobian.norm()))
        << "landmark " << l << "\n"
        << numeric << "\n"
        << p->jacobian;
    ++checked;
  }
  EXPECT_GE(checked, 6);
}

TEST_F(FilterOnBlobs, UpdateCorrectsAPerturbedPoseTowardTheTruth) {
  const Eigen::Vector3d truth(0.62, -0.17, 0.05);
  PoseEstimate prior = start();
  prior.mean = truth + Eigen::Vector3d(0.12, -0.09, 0.04);
  VisualMapFilter f = scene.trained(prior);
  rt::VirtualClock clock;
  const rt::Deadline later(clock, 1'000'000'000);
  const double pan = f.pan_to_map_heading();
  const cv::Mat im = scene.render(f.camera_position(truth), truth.z() + pan);
  const double before = (f.pose().mean.head<2>() - truth.head<2>()).norm();
  const FilterUpdateStats s = f.update(im, pan, later);
  ASSERT_EQ(s.status, FilterStatus::kUpdated);
  EXPECT_GE(s.accepted, 5);
  EXPECT_GE(s.gate, f.params().gate_base);
  const double after = (f.pose().mean.head<2>() - truth.head<2>()).norm();
  EXPECT_LT(after, 0.3 * before);
  EXPECT_LT(std::abs(wrap_angle(f.pose().mean.z() - truth.z())), 0.02);
  EXPECT_LT(f.pose().covariance.trace(), prior.covariance.trace());
}

TEST_F(FilterOnBlobs, GatesOutAGrossMismatchAndKeepsTheRest) {
  const Eigen::Vector3d truth(0.55, 0.05, 0.0);
  PoseEstimate prior = start();
  prior.mean = truth;
  prior.covariance = Eigen::Vector3d(1e-4, 1e-4, 1e-5).asDiagonal();
  VisualMapFilter f = scene.trained(prior);
  std::vector<FilterMatch> matches;
  for (int l = 0; l < static_cast<int>(f.landmarks().size()); ++l) {
    const auto p = f.predict_observation(l, truth, 0.0);
    if (!p) continue;
    FilterMatch m;
    m.landmark = l;
    m.uv = p->uv;
    matches.push_back(m);
  }
  ASSERT_GE(matches.size(), 6u);
  matches[2].uv += Eigen::Vector2d(70.0, -30.0);
  const FilterUpdateStats s = f.update_with(matches.data(), static_cast<int>(matches.size()), 0.0);
  EXPECT_EQ(s.status, FilterStatus::kUpdated);
  EXPECT_EQ(s.accepted, static_cast<int>(matches.size()) - 1);
  EXPECT_FALSE(f.last_matches()[2].accepted);
  EXPECT_GT(f.last_matches()[2].gate_value, s.gate);
  EXPECT_LT((f.pose().mean.head<2>() - truth.head<2>()).norm(), 0.01);
  // Matches given from outside name no candidates of an image: never a map image.
  PoseEstimate beyond = f.pose();
  beyond.mean = Eigen::Vector3d(1.15, 0.0, 0.0);
  f.set_pose(beyond);
  EXPECT_FALSE(f.update_map().has_value());
}

TEST_F(FilterOnBlobs, CorrelatedObservationsAreFusedWithAnInflatedR) {
  const Eigen::Vector3d truth(0.55, 0.05, 0.0);
  PoseEstimate prior = start();
  prior.mean = truth + Eigen::Vector3d(0.05, -0.04, 0.01);
  VisualMapFilterParams independent = BlobScene::params();
  independent.observation_correlation = 0.0;
  VisualMapFilterParams correlated = independent;
  correlated.observation_correlation = 0.5;
  VisualMapFilter a = scene.trained(prior, independent);
  VisualMapFilter b = scene.trained(prior, correlated);
  std::vector<FilterMatch> matches;
  for (int l = 0; l < static_cast<int>(a.landmarks().size()); ++l) {
    const auto p = a.predict_observation(l, truth, 0.0);
    if (!p) continue;
    FilterMatch m;
    m.landmark = l;
    m.uv = p->uv;
    matches.push_back(m);
  }
  const int n = static_cast<int>(matches.size());
  ASSERT_GE(n, 6);
  const FilterUpdateStats sa = a.update_with(matches.data(), n, 0.0);
  const FilterUpdateStats sb = b.update_with(matches.data(), n, 0.0);
  EXPECT_EQ(sa.accepted, n);
  EXPECT_EQ(sb.accepted, n);
  // R (1 + rho (n - 1)): a larger posterior covariance, by at most the inflation (the prior
  // keeps its weight), and a smaller step from the same innovations, both toward the truth.
  const double ratio = b.pose().covariance.topLeftCorner<2, 2>().trace() /
                       a.pose().covariance.topLeftCorner<2, 2>().trace();
  EXPECT_GT(ratio, 1.5);
  EXPECT_LT(ratio, 1.0 + 0.5 * (n - 1) + 0.1);
  EXPECT_LT(sb.correction.head<2>().norm(), sa.correction.head<2>().norm());
  const double before = (prior.mean.head<2>() - truth.head<2>()).norm();
  EXPECT_LT((a.pose().mean.head<2>() - truth.head<2>()).norm(), 0.5 * before);
  EXPECT_LT((b.pose().mean.head<2>() - truth.head<2>()).norm(), 0.8 * before);
}

TEST_F(FilterOnBlobs, ExpiredDeadlineOrBadImageLeavesThePrediction) {
  VisualMapFilter f = scene.trained(start());
  // Beyond the grid, where a good update would give the map a new image.
  PoseEstimate beyond = start();
  beyond.mean = Eigen::Vector3d(1.15, 0.0, 0.0);
  f.set_pose(beyond);
  rt::VirtualClock clock(10);
  const rt::Deadline past(clock, 5);
  const Eigen::Vector3d before = f.pose().mean;
  const cv::Mat im = scene.render(f.camera_position(before), 0.0);
  EXPECT_EQ(f.update(im, 0.0, past).status, FilterStatus::kDeadlineMissed);
  EXPECT_FALSE(f.update_map().has_value()) << "a map image from an update that did not run";
  const rt::Deadline later(clock, 1'000'000'000);
  EXPECT_EQ(f.update(cv::Mat(10, 10, CV_8UC1), 0.0, later).status, FilterStatus::kBadImage);
  EXPECT_EQ(f.update(cv::Mat(BlobScene::kHeight, BlobScene::kWidth, CV_8UC3), 0.0, later).status,
            FilterStatus::kBadImage);
  EXPECT_EQ(f.pose().mean, before);
  EXPECT_NE(message_of([&] {
              f.insert(cv::Mat(10, 10, CV_8UC1), before, 0.0);
            }).find("map image of 10x10"),
            std::string::npos);
  EXPECT_NE(message_of([&] {
              f.insert(im, Eigen::Vector3d(std::nan(""), 0, 0), 0.0);
            }).find("non-finite pose"),
            std::string::npos);
}

TEST_F(FilterOnBlobs, EmptyMapIsReportedAndTheFirstImageMustHaveCandidates) {
  VisualMapFilter f(BlobScene::params(), MotionParams{}, BlobScene::kWidth, BlobScene::kHeight,
                    start());
  rt::VirtualClock clock;
  const rt::Deadline later(clock, 1'000'000'000);
  const cv::Mat im = scene.render({0.2, 0.0}, 0.0);
  EXPECT_EQ(f.update(im, 0.0, later).status, FilterStatus::kEmptyMap);
  const cv::Mat flat(BlobScene::kHeight, BlobScene::kWidth, CV_8UC1, cv::Scalar(90));
  EXPECT_NE(message_of([&] {
              f.insert(flat, Eigen::Vector3d::Zero(), 0.0);
            }).find("first map image has 0 landmark candidates"),
            std::string::npos);
}

TEST_F(FilterOnBlobs, MapUpdateAddsAnImageOnlyWhereNoneIsNear) {
  PoseEstimate prior = start();
  VisualMapFilter f = scene.trained(prior);
  rt::VirtualClock clock;
  const rt::Deadline later(clock, 1'000'000'000);
  // On a grid pose: an image is near, the map stays as it is.
  const Eigen::Vector3d on_grid(0.4, 0.1, 0.0);
  prior.mean = on_grid;
  f.set_pose(prior);
  f.update(scene.render(f.camera_position(on_grid), 0.0), 0.0, later);
  EXPECT_FALSE(f.update_map().has_value());
  EXPECT_EQ(f.images(), 37);  // the 6 x 6 grid and the centre it starts from
  // Beyond the grid: a new image, its matched observations added to existing landmarks.
  const Eigen::Vector3d beyond(1.15, 0.0, 0.0);
  prior.mean = beyond;
  f.set_pose(prior);
  const FilterUpdateStats s = f.update(scene.render(f.camera_position(beyond), 0.0), 0.0, later);
  EXPECT_GT(s.matched, 3);
  const auto inserted = f.update_map();
  ASSERT_TRUE(inserted.has_value());
  EXPECT_EQ(inserted->image, 37);
  EXPECT_EQ(inserted->matched, s.matched);
  EXPECT_EQ(f.images(), 38);
  EXPECT_TRUE(f.has_image_near(beyond));
  // The same update again cannot be inserted twice.
  EXPECT_FALSE(f.update_map().has_value());
}

TEST(VisualMapFilter, PredictFollowsTheMotionModel) {
  PoseEstimate s;
  s.mean = Eigen::Vector3d(1.0, 2.0, 0.3);
  VisualMapFilter f(BlobScene::params(), MotionParams{}, BlobScene::kWidth, BlobScene::kHeight, s);
  const MotionModel m{MotionParams{}};
  const MotionInput u(0.2, 0.1, 0.0);
  RobotState r;
  r.mean.head<3>() = s.mean;
  const RobotState expected = m.predict(r, u);
  f.predict(u);
  EXPECT_LT((f.pose().mean - expected.mean.head<3>()).norm(), 1e-12);
  EXPECT_LT((f.pose().covariance - expected.covariance.topLeftCorner<3, 3>()).norm(), 1e-15);
  EXPECT_GT(f.pose().covariance.trace(), 0.0);
}

}  // namespace
}  // namespace scooter::estimation
