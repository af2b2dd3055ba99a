// Landmarks on reference planes (Moon, Miura, Shirai sec. 2.3-4.2): every equation's Jacobian
// against numerical differentiation, the reference planes fitted to map points, plane and
// boundary-edge detection on synthetic disparities, the whole extraction on a rendered pair,
// the plane-constrained Kalman estimate, the landmark store, and bad input.
#include "estimation/landmarks.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "estimation/dense_disparity.hpp"
#include "estimation/object_points.hpp"
#include "estimation/reference_planes.hpp"
#include "tests/unit/estimation/partition_scene.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

template <int Rows, int Cols, typename F>
Eigen::Matrix<double, Rows, Cols> numeric_jacobian(F&& f, Eigen::Matrix<double, Cols, 1> x) {
  Eigen::Matrix<double, Rows, Cols> j;
  for (int i = 0; i < Cols; ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(x(i)));
    Eigen::Matrix<double, Cols, 1> a = x, b = x;
    a(i) += h;
    b(i) -= h;
    j.col(i) = (f(a) - f(b)) / (2.0 * h);
  }
  return j;
}

CameraModel camera() {
  CameraModel c;
  c.focal_px = 420.0;
  c.baseline_m = 0.12;
  return c;
}

const Eigen::Vector2d kHead(-0.2, 0.05);
const MotionState kState(1.0, 2.0, 0.3, -0.2);
const Eigen::Vector2d kMapPoint(4.5, 3.0);

TEST(LandmarkEquations, ProjectionInvertsStereoPosition) {
  const Eigen::Vector2d i = project_point(kState, kMapPoint, camera(), kHead);
  const Eigen::Vector2d q = world_to_head(kState, kMapPoint, kHead);
  const Eigen::Vector2d back = stereo_position(i(0), i(1), camera().focal_px, camera().baseline_m);
  EXPECT_NEAR((back - q).norm(), 0.0, 1e-9);
  EXPECT_NEAR(predicted_disparity(kState, kMapPoint, camera(), kHead),
              camera().focal_px * camera().baseline_m / q.x(), 1e-9);
}

TEST(LandmarkEquations, ProjectionJacobiansMatchNumericalDifferentiation) {
  // Eq. (4)-(5).
  const auto fx = [](const Eigen::Vector4d& x) {
    return project_point(x, kMapPoint, camera(), kHead);
  };
  const auto fm = [](const Eigen::Vector2d& m) {
    return project_point(kState, m, camera(), kHead);
  };
  const Eigen::Matrix<double, 2, 4> jx =
      project_point_state_jacobian(kState, kMapPoint, camera(), kHead);
  const Eigen::Matrix2d jm = project_point_map_jacobian(kState, kMapPoint, camera(), kHead);
  EXPECT_LT((jx - numeric_jacobian<2, 4>(fx, kState)).norm(), 1e-4 * jx.norm());
  EXPECT_LT((jm - numeric_jacobian<2, 2>(fm, kMapPoint)).norm(), 1e-4 * jm.norm());

  // Eq. (5) and (9) put together from those Jacobians.
  const Eigen::Matrix4d sx = Eigen::Vector4d(1e-3, 2e-3, 1e-4, 3e-5).asDiagonal();
  const Eigen::Matrix2d sm = Eigen::Vector2d(4e-4, 1e-4).asDiagonal();
  const Eigen::Matrix2d si = projection_covariance(kState, sx, kMapPoint, sm, camera(), kHead);
  EXPECT_LT((si - (jx * sx * jx.transpose() + jm * sm * jm.transpose())).norm(), 1e-9);
  const Eigen::RowVector2d diff(1.0, -1.0);
  const double expected = (diff * si * diff.transpose())(0, 0) + 2.0 * 0.5 * 0.5;
  EXPECT_NEAR(disparity_variance(kState, sx, kMapPoint, sm, camera(), kHead, 0.5), expected, 1e-9);
}

TEST(LandmarkEquations, HeadToWorldInvertsWorldToHeadWithItsJacobian) {
  const Eigen::Vector2d p = world_to_head(kState, kMapPoint, kHead);
  EXPECT_NEAR((head_to_world(kState, p, kHead) - kMapPoint).norm(), 0.0, 1e-12);
  const auto f = [&](const Eigen::Vector4d& x) { return head_to_world(x, p, kHead); };
  const Eigen::Matrix<double, 2, 4> j = head_to_world_state_jacobian(kState, p, kHead);
  EXPECT_LT((j - numeric_jacobian<2, 4>(f, kState)).norm(), 1e-6 * j.norm());
}

TEST(LandmarkEquations, PlanePointJacobianMatchesNumericalDifferentiation) {
  const auto f = [](const Eigen::Vector3d& v) {
    return plane_point_at_column(v(0), v.tail<2>(), camera());
  };
  const Eigen::Vector3d at(-37.0, 3.9, 0.35);
  const Eigen::Matrix<double, 2, 3> j =
      plane_point_at_column_jacobian(at(0), at.tail<2>(), camera());
  EXPECT_LT((j - numeric_jacobian<2, 3>(f, at)).norm(), 1e-5 * j.norm());
  // The point lies on the plane and on the left camera's ray through that column.
  const Eigen::Vector2d p = f(at);
  EXPECT_NEAR(plane_residual(p, at.tail<2>()), 0.0, 1e-12);
  const double xl = camera().focal_px * (0.5 * camera().baseline_m - p.y()) / p.x();
  EXPECT_NEAR(xl, at(0), 1e-9);
}

TEST(LandmarkEquations, PlaneResidualJacobiansMatchNumericalDifferentiation) {
  // Eq. (12)-(13).
  const Eigen::Vector2d p(4.1, -0.7), l(4.0, 0.2);
  const auto fp = [&](const Eigen::Vector2d& v) {
    return Eigen::Matrix<double, 1, 1>(plane_residual(v, l));
  };
  const auto fl = [&](const Eigen::Vector2d& v) {
    return Eigen::Matrix<double, 1, 1>(plane_residual(p, v));
  };
  EXPECT_LT((plane_residual_point_jacobian(p, l) - numeric_jacobian<1, 2>(fp, p)).norm(), 1e-7);
  EXPECT_LT((plane_residual_line_jacobian(p, l) - numeric_jacobian<1, 2>(fl, l)).norm(), 1e-7);
}

TEST(LandmarkEquations, WorldPositionJacobiansMatchNumericalDifferentiation) {
  // Eq. (14)-(15).
  const Eigen::Vector2d me(5.5, 3.0), mo(5.45, 5.2), pb(4.0, 0.1), pf(4.05, 1.2);
  const LandmarkPositionJacobians j = landmark_world_position_jacobians(me, mo, pb, pf);
  const auto f_pb = [&](const Eigen::Vector2d& v) {
    return landmark_world_position(me, mo, v, pf);
  };
  const auto f_pf = [&](const Eigen::Vector2d& v) {
    return landmark_world_position(me, mo, pb, v);
  };
  const auto f_me = [&](const Eigen::Vector2d& v) {
    return landmark_world_position(v, mo, pb, pf);
  };
  const auto f_mo = [&](const Eigen::Vector2d& v) {
    return landmark_world_position(me, v, pb, pf);
  };
  EXPECT_LT((j.d_pb - numeric_jacobian<2, 2>(f_pb, pb)).norm(), 1e-6);
  EXPECT_LT((j.d_pf - numeric_jacobian<2, 2>(f_pf, pf)).norm(), 1e-6);
  EXPECT_LT((j.d_me - numeric_jacobian<2, 2>(f_me, me)).norm(), 1e-6);
  EXPECT_LT((j.d_mo - numeric_jacobian<2, 2>(f_mo, mo)).norm(), 1e-6);
  // The landmark lies on the map's plane, d_p from the edge.
  const Eigen::Vector2d p = landmark_world_position(me, mo, pb, pf);
  EXPECT_NEAR((p - me).norm(), (pf - pb).norm(), 1e-12);
  EXPECT_NEAR(std::abs((mo - me).normalized().dot((p - me).normalized())), 1.0, 1e-12);
  // Eq. (15) has rank 1, along the plane.
  const Eigen::Matrix2d cov =
      j.d_pb * (1e-4 * Eigen::Matrix2d::Identity()) * j.d_pb.transpose() +
      j.d_pf * Eigen::Vector2d(4e-4, 1e-5).asDiagonal() * j.d_pf.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  EXPECT_LT(eig.eigenvalues()(0), 1e-12 * eig.eigenvalues()(1));
  EXPECT_NEAR(std::abs(eig.eigenvectors().col(1).dot((mo - me).normalized())), 1.0, 1e-9);
}

TEST(LandmarkKalman, EstimateWithinThreeSigmaAndCovarianceShrinks) {
  // A feature on the plane forward = 4 + 0.1 left, observed by stereo with its covariance
  // (Eq. 3-4); the plane known to Sigma_l. Samples of both errors drawn from their models.
  const CameraModel cam = camera();
  const Eigen::Vector2d line(4.0, 0.1);
  const Eigen::Matrix2d line_cov = Eigen::Vector2d(1e-4, 1e-5).asDiagonal();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  const Eigen::LLT<Eigen::Matrix2d> line_chol(line_cov);
  int within = 0, smaller = 0;
  const int trials = 2000;
  for (int k = 0; k < trials; ++k) {
    const double left = -1.0 + 2.0 * k / trials;
    const Eigen::Vector2d truth(line(0) + line(1) * left, left);
    const Eigen::Vector2d i =
        project_point(MotionState(0, 0, 0, 0), truth, cam, Eigen::Vector2d::Zero());
    const double xl = i(0) + 0.5 * n01(rng), xr = i(1) + 0.5 * n01(rng);
    const Eigen::Vector2d p = stereo_position(xl, xr, cam.focal_px, cam.baseline_m);
    const Eigen::Matrix2d p_cov = stereo_covariance(xl, xr, cam.focal_px, cam.baseline_m, 0.5);
    const Eigen::Vector2d l = line + line_chol.matrixL() * Eigen::Vector2d(n01(rng), n01(rng));
    PlaneConstrainedEstimate est;
    ASSERT_TRUE(constrain_to_plane(p, p_cov, l, line_cov, est));
    const Eigen::Vector2d e = est.mean - truth;
    within += e.dot(est.covariance.inverse() * e) <= 9.0;
    smaller += est.covariance.determinant() < p_cov.determinant() &&
               est.covariance.trace() < p_cov.trace();
  }
  EXPECT_GE(within, 0.97 * trials);
  EXPECT_EQ(smaller, trials);
}

TEST(LandmarkKalman, NonFiniteInputIsRefused) {
  PlaneConstrainedEstimate est;
  est.mean = Eigen::Vector2d(1, 2);
  const Eigen::Matrix2d good = 1e-3 * Eigen::Matrix2d::Identity();
  Eigen::Matrix2d bad = good;
  bad(0, 1) = kNaN;
  EXPECT_FALSE(constrain_to_plane({4.0, 0.0}, bad, {4.0, 0.0}, good, est));
  EXPECT_FALSE(constrain_to_plane({4.0, 0.0}, good, {4.0, 0.0}, bad, est));
  EXPECT_FALSE(constrain_to_plane({kNaN, 0.0}, good, {4.0, 0.0}, good, est));
  EXPECT_FALSE(constrain_to_plane({4.0, 0.0}, Eigen::Matrix2d::Zero(), {4.0, 0.0},
                                  Eigen::Matrix2d::Zero(), est));
  EXPECT_EQ(est.mean, Eigen::Vector2d(1, 2));  // untouched
}

// --- Reference planes ------------------------------------------------------------------------

std::vector<MapPoint> sample_segment(Eigen::Vector2d a, Eigen::Vector2d b, double spacing,
                                     double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<MapPoint> out;
  const double length = (b - a).norm();
  for (double s = 0.0; s <= length + 1e-9; s += spacing) {
    MapPoint p;
    p.position = a + (b - a) * (s / length) + sigma * Eigen::Vector2d(n01(rng), n01(rng));
    p.covariance = sigma * sigma * Eigen::Matrix2d::Identity();
    out.push_back(p);
  }
  return out;
}

TEST(ReferencePlanes, FitsSegmentsOfAnLShapeAndAGap) {
  std::mt19937_64 rng(5);
  std::vector<MapPoint> points;
  // An L: (0,0)-(3,0) and (3,0)-(3,2); and (5,0)-(7,0) beyond a 2 m gap on the first line.
  for (auto seg : {std::pair{Eigen::Vector2d(0, 0), Eigen::Vector2d(3, 0)},
                   std::pair{Eigen::Vector2d(3, 0.05), Eigen::Vector2d(3, 2)},
                   std::pair{Eigen::Vector2d(5, 0), Eigen::Vector2d(7, 0)}}) {
    const auto s = sample_segment(seg.first, seg.second, 0.02, 0.005, rng);
    points.insert(points.end(), s.begin(), s.end());
  }
  ReferencePlaneParams params;
  const std::vector<ReferencePlane> planes = fit_reference_planes(points, params);
  ASSERT_EQ(planes.size(), 3u);
  auto find = [&](Eigen::Vector2d a, Eigen::Vector2d b) -> const ReferencePlane* {
    for (const ReferencePlane& p : planes) {
      if (((p.m1.position - a).norm() < 0.1 && (p.m2.position - b).norm() < 0.1) ||
          ((p.m1.position - b).norm() < 0.1 && (p.m2.position - a).norm() < 0.1))
        return &p;
    }
    return nullptr;
  };
  const ReferencePlane* bottom = find({0, 0}, {3, 0});
  const ReferencePlane* side = find({3, 0}, {3, 2});
  const ReferencePlane* far = find({5, 0}, {7, 0});
  ASSERT_NE(bottom, nullptr);
  ASSERT_NE(side, nullptr);
  ASSERT_NE(far, nullptr);
  // Endpoints within 3 sigma of the truth, the normal across the segment.
  for (const BoundaryEdge* edge : {&far->m1, &far->m2}) {
    const Eigen::Vector2d truth(edge->position.x() < 6.0 ? 5.0 : 7.0, 0.0);
    const Eigen::Vector2d e = edge->position - truth;
    EXPECT_LE(e.dot(edge->covariance.inverse() * e), 9.0) << e.transpose();
  }
  EXPECT_NEAR(std::abs(far->normal.y()), 1.0, 1e-3);
  EXPECT_LT(far->rms_m, 0.01);
  // The corner at (3, 0): the bottom segment's edge there is blocked from above (+y, where
  // the side wall stands), free from below; its other end (0, 0) is free both ways.
  const BoundaryEdge& corner =
      (bottom->m1.position - Eigen::Vector2d(3, 0)).norm() < 0.1 ? bottom->m1 : bottom->m2;
  const BoundaryEdge& open =
      (bottom->m1.position - Eigen::Vector2d(3, 0)).norm() < 0.1 ? bottom->m2 : bottom->m1;
  EXPECT_FALSE(bottom->edge_usable(corner, {1.5, 1.0}));
  EXPECT_TRUE(bottom->edge_usable(corner, {1.5, -1.0}));
  EXPECT_TRUE(bottom->edge_usable(open, {1.5, 1.0}));
}

TEST(ReferencePlanes, SkipsNonFinitePointsAndRefusesBadParameters) {
  std::mt19937_64 rng(9);
  std::vector<MapPoint> points = sample_segment({0, 0}, {2, 0}, 0.02, 0.003, rng);
  MapPoint bad;
  bad.position = {1.0, 0.0};
  bad.covariance(0, 0) = kNaN;
  points.push_back(bad);
  bad.position = {kNaN, 0.0};
  bad.covariance = Eigen::Matrix2d::Identity();
  points.push_back(bad);
  const auto planes = fit_reference_planes(points, ReferencePlaneParams{});
  ASSERT_EQ(planes.size(), 1u);
  EXPECT_TRUE(planes[0].m1.position.allFinite() && planes[0].m1.covariance.allFinite());
  EXPECT_TRUE(fit_reference_planes(std::vector<MapPoint>{}, ReferencePlaneParams{}).empty());

  ReferencePlaneParams p;
  p.max_gap_m = -1.0;
  try {
    fit_reference_planes(points, p);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_gap_m"), std::string::npos) << e.what();
  }
}

TEST(ReferencePlanes, FromTheObjectMapUseVerifiedPointsOnly) {
  std::mt19937_64 rng(13);
  MapParams mp;
  mp.capacity = 2000;
  ObjectMap map(mp);
  for (MapPoint p : sample_segment({0, 0}, {2, 0}, 0.02, 0.003, rng)) ASSERT_TRUE(map.insert(p));
  // A second wall of tentative points only: not a plane.
  for (MapPoint p : sample_segment({0, 1}, {2, 1}, 0.02, 0.003, rng)) {
    p.tentative = true;
    ASSERT_TRUE(map.insert(p));
  }
  const auto planes = fit_reference_planes(map, ReferencePlaneParams{});
  ASSERT_EQ(planes.size(), 1u);
  EXPECT_NEAR(planes[0].m1.position.y(), 0.0, 0.02);
  EXPECT_NEAR(planes[0].width_m(), 2.0, 0.05);
  // No map, no planes, nothing to look at.
  const auto none = fit_reference_planes(ObjectMap(mp), ReferencePlaneParams{});
  EXPECT_TRUE(none.empty());
  RobotState state;
  int order[2];
  EXPECT_EQ(rank_reference_planes(none, state, StereoParams{}, LandmarkParams{}, order), 0);
}

// --- Plane and boundary-edge detection on synthetic disparities ------------------------------

StereoParams stereo_params() {
  StereoParams s;
  s.camera = camera();
  s.camera_height_m = 1.0;
  s.head_offset_m = Eigen::Vector2d::Zero();
  return s;
}

// A plane forward = 4 m from left = +0.6 to -0.8 (head frame = world at the origin pose) in
// front of a background at `background_m` (farther: a boundary edge; or a wall that continues
// nearer: a concave corner). Rows between the floor and ceiling limits are filled.
cv::Mat synthetic_disparity(const CameraModel& cam, double background_m, bool corner) {
  cv::Mat d(cam.height, cam.width, CV_16SC1, cv::Scalar(0));
  const double hb = 0.5 * cam.baseline_m, fb = cam.focal_px * cam.baseline_m;
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> jitter(-1, 1);
  for (int u = 0; u < cam.width; ++u) {
    const double xl = u - cam.cx_px;
    // Left camera's ray: left = hb - xl F / f; on the plane F = 4.
    const double left = hb - xl * 4.0 / cam.focal_px;
    double depth = background_m;
    if (left <= 0.6 && left >= -0.8) {
      depth = 4.0;
    } else if (corner && left < -0.8) {
      depth = 4.0 - 0.8 * (-0.8 - left);  // the next wall comes nearer past the corner
    }
    for (int v = 40; v < cam.height - 40; ++v)
      d.at<int16_t>(v, u) = static_cast<int16_t>(std::lround(16.0 * fb / depth) + jitter(rng));
  }
  return d;
}

ReferencePlane plane_at_four_metres() {
  ReferencePlane p;
  p.m1.position = {4.0, 0.6};
  p.m2.position = {4.0, -0.8};
  p.m1.covariance = p.m2.covariance = 1e-4 * Eigen::Matrix2d::Identity();
  p.normal = {1.0, 0.0};
  p.points = 100;
  return p;
}

RobotState origin_state() {
  RobotState s;
  s.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  return s;
}

TEST(PlaneDetection, FitsThePlaneAndFindsBothBoundaryEdges) {
  const StereoParams stereo = stereo_params();
  LandmarkExtractor extractor(stereo, LandmarkParams{});
  const cv::Mat disparity = synthetic_disparity(stereo.camera, 8.0, false);
  const PlaneDetection& det =
      extractor.detect_plane(disparity, origin_state(), plane_at_four_metres(), 3);
  ASSERT_EQ(det.status, PlaneStatus::kOk) << to_string(det.status);
  EXPECT_EQ(det.plane_index, 3);
  // The line forward = 4 + 0 left, within 3 sigma.
  const Eigen::Vector2d e = det.line - Eigen::Vector2d(4.0, 0.0);
  EXPECT_LE(e.dot(det.line_covariance.inverse() * e), 9.0) << det.line.transpose();
  EXPECT_GT(det.pixels, 1000);
  // Both edges, at the true columns within 3 sigma, in the head frame within 3 sigma.
  const CameraModel& cam = stereo.camera;
  const double hb = 0.5 * cam.baseline_m;
  for (int k = 0; k < 2; ++k) {
    const EdgeDetection& edge = det.edge[k];
    ASSERT_TRUE(edge.found) << k;
    const double left = k == 0 ? 0.6 : -0.8;
    const double true_column = cam.cx_px + cam.focal_px * (hb - left) / 4.0;
    EXPECT_LE(std::abs(edge.column_px - true_column), 3.0 * edge.sigma_px)
        << k << ": " << edge.column_px << " vs " << true_column;
    EXPECT_GE(true_column, edge.window_lo_px);
    EXPECT_LE(true_column, edge.window_hi_px);
    const Eigen::Vector2d he = edge.head - Eigen::Vector2d(4.0, left);
    EXPECT_LE(he.dot(edge.head_covariance.inverse() * he), 9.0) << k;
  }
  EXPECT_GE(det.attentive, 0);
  // The mask marks the plane, not the background.
  EXPECT_EQ(extractor.plane_mask().at<uint8_t>(240, 320), 1);
  EXPECT_EQ(extractor.plane_mask().at<uint8_t>(240, 5), 0);
}

TEST(PlaneDetection, ConcaveCornerIsNoBoundaryEdge) {
  const StereoParams stereo = stereo_params();
  LandmarkExtractor extractor(stereo, LandmarkParams{});
  const cv::Mat disparity = synthetic_disparity(stereo.camera, 8.0, true);
  const PlaneDetection& det =
      extractor.detect_plane(disparity, origin_state(), plane_at_four_metres(), 0);
  ASSERT_EQ(det.status, PlaneStatus::kOk);
  EXPECT_TRUE(det.edge[0].found);   // the free edge on the left
  EXPECT_FALSE(det.edge[1].found);  // the corner on the right
  EXPECT_EQ(det.attentive, 0);
}

TEST(PlaneDetection, EdgeNotWhereTheMapHasItIsRejected) {
  // The map's edge 0.3 m off the one in the image, with a tight map covariance: the
  // detected edge is not the map's (sec. 4.2), so it is not found.
  const StereoParams stereo = stereo_params();
  LandmarkParams params;
  params.min_window_px = 60.0;  // wide enough to see the true edge
  LandmarkExtractor extractor(stereo, params);
  const cv::Mat disparity = synthetic_disparity(stereo.camera, 8.0, false);
  ReferencePlane plane = plane_at_four_metres();
  plane.m1.position = {4.0, 0.9};
  const PlaneDetection& det = extractor.detect_plane(disparity, origin_state(), plane, 0);
  EXPECT_FALSE(det.edge[0].found);
  EXPECT_GT(det.edge[0].map_chi2, params.gate_chi2);
  EXPECT_GT(extractor.stats().edges_off_map, 0);
}

TEST(PlaneDetection, BadInputGivesAStatusAndNoNaN) {
  const StereoParams stereo = stereo_params();
  LandmarkExtractor extractor(stereo, LandmarkParams{});
  const cv::Mat good = synthetic_disparity(stereo.camera, 8.0, false);
  const ReferencePlane plane = plane_at_four_metres();
  EXPECT_EQ(extractor.detect_plane(cv::Mat(), origin_state(), plane, 0).status,
            PlaneStatus::kBadInput);
  cv::Mat float_disparity;
  good.convertTo(float_disparity, CV_32F);
  EXPECT_EQ(extractor.detect_plane(float_disparity, origin_state(), plane, 0).status,
            PlaneStatus::kBadInput);
  EXPECT_EQ(extractor.detect_plane(good(cv::Rect(0, 0, 320, 240)).clone(), origin_state(), plane, 0)
                .status,
            PlaneStatus::kBadInput);
  RobotState nan_state = origin_state();
  nan_state.covariance(2, 2) = kNaN;
  EXPECT_EQ(extractor.detect_plane(good, nan_state, plane, 0).status, PlaneStatus::kBadInput);
  ReferencePlane nan_plane = plane;
  nan_plane.m1.covariance(0, 0) = kNaN;
  EXPECT_EQ(extractor.detect_plane(good, origin_state(), nan_plane, 0).status,
            PlaneStatus::kBadPlane);
  ReferencePlane zero = plane;
  zero.m2 = zero.m1;
  EXPECT_EQ(extractor.detect_plane(good, origin_state(), zero, 0).status, PlaneStatus::kBadPlane);
  ReferencePlane behind = plane;
  behind.m1.position.x() = behind.m2.position.x() = -4.0;
  EXPECT_EQ(extractor.detect_plane(good, origin_state(), behind, 0).status,
            PlaneStatus::kNotInView);
  // No disparity at all (a blank wall): too few pixels, and nothing extracted after it.
  const cv::Mat blank(stereo.camera.height, stereo.camera.width, CV_16SC1, cv::Scalar(-16));
  EXPECT_EQ(extractor.detect_plane(blank, origin_state(), plane, 0).status,
            PlaneStatus::kTooFewPixels);
  VerticalSegmentStereo segments(stereo, VerticalSegmentParams{});
  EXPECT_EQ(extractor.extract(blank, segments, plane), 0);
  EXPECT_TRUE(extractor.landmarks().empty());
  for (PlaneStatus s :
       {PlaneStatus::kOk, PlaneStatus::kBadInput, PlaneStatus::kBadPlane, PlaneStatus::kNotInView,
        PlaneStatus::kTooFewPixels, PlaneStatus::kFitFailed, PlaneStatus::kNoBoundaryEdge})
    EXPECT_GT(std::string(to_string(s)).size(), 1u);
}

TEST(LandmarkParamsValidation, NamesTheBadField) {
  LandmarkParams p;
  p.block_size = 14;
  try {
    LandmarkExtractor extractor(stereo_params(), p);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("block_size = 14"), std::string::npos) << e.what();
  }
  p = LandmarkParams{};
  p.min_length_similarity = 1.5;
  EXPECT_THROW(LandmarkMap{p}, std::invalid_argument);
}

TEST(ReferencePlaneRanking, PrefersTheFaceOnPlaneInView) {
  const StereoParams stereo = stereo_params();
  std::vector<ReferencePlane> planes(3, plane_at_four_metres());
  planes[1].m1.position = {-4.0, 0.6};  // behind
  planes[1].m2.position = {-4.0, -0.8};
  planes[2].m1.position = {6.0, 0.3};  // farther, narrower in the image
  planes[2].m2.position = {6.0, -0.5};
  int order[4] = {-1, -1, -1, -1};
  EXPECT_EQ(rank_reference_planes(planes, origin_state(), stereo, LandmarkParams{}, order), 2);
  EXPECT_EQ(order[0], 0);
  EXPECT_EQ(order[1], 2);
  EXPECT_EQ(choose_reference_plane(planes, origin_state(), stereo, LandmarkParams{}), 0);
  RobotState away = origin_state();
  away.mean(3) = 3.0;  // the head looks backwards
  EXPECT_EQ(choose_reference_plane(std::span(planes).first(1), away, stereo, LandmarkParams{}), -1);
}

// --- The whole extraction on a rendered pair --------------------------------------------------

using testing::RenderedPartition;

const RenderedPartition& rendered_partition() {
  static const RenderedPartition scene = testing::render_partition();
  return scene;
}

TEST(LandmarkExtraction, LandmarksOnARenderedPartitionLieOnItWithinThreeSigma) {
  const RenderedPartition& r = rendered_partition();
  DenseDisparity dense(testing::partition_dense_params(), 320, 240);
  const cv::Mat& disparity = dense.compute(r.pair.left, r.pair.right);
  VerticalSegmentStereo segments(r.stereo, VerticalSegmentParams{});
  ASSERT_EQ(segments.process(r.pair.left, r.pair.right, 0.0), StereoStatus::kOk);
  LandmarkExtractor extractor(r.stereo, testing::partition_landmark_params());
  const PlaneDetection& det = extractor.detect_plane(disparity, origin_state(), r.plane, 0);
  ASSERT_EQ(det.status, PlaneStatus::kOk) << to_string(det.status);
  const int n = extractor.extract(disparity, segments, r.plane);
  ASSERT_GT(n, 0) << "candidates " << extractor.stats().candidates;
  int within = 0;
  for (const ExtractedLandmark& lm : extractor.landmarks()) {
    // The true point: on the plane forward = 3 where the right camera's ray meets it.
    const double xr = lm.column_px - r.stereo.camera.cx_px;
    const double left = -0.12 - xr * 3.0 / r.stereo.camera.focal_px;
    const Eigen::Vector2d truth(3.0, left);
    const Eigen::Vector2d e = lm.head - truth;
    within += e.dot(lm.head_covariance.inverse() * e) <= 9.0;
    EXPECT_GT(left, -0.5);  // between the edges
    EXPECT_LT(left, 0.7);
    EXPECT_LT(lm.head_covariance.determinant(), lm.head_observed_covariance.determinant());
    EXPECT_TRUE(lm.world.allFinite() && lm.world_covariance.allFinite());
    EXPECT_NEAR(lm.world.x(), 3.0, 0.05);  // on the map's plane
  }
  EXPECT_GE(within, 0.9 * n);
  // Every candidate has a fate; the counts add up.
  const LandmarkStats& st = extractor.stats();
  EXPECT_EQ(st.candidates, st.landmarks + st.false_match + st.off_plane + st.near_edge +
                               st.dissimilar + st.filter_failed);
}

TEST(LandmarkExtraction, LengthSimilarityFilterDropsDissimilarPairs) {
  // Eq. (11) at its strictest: only pairs of equal length pass.
  const RenderedPartition& r = rendered_partition();
  DenseDisparity dense(testing::partition_dense_params(), 320, 240);
  const cv::Mat& disparity = dense.compute(r.pair.left, r.pair.right);
  VerticalSegmentStereo segments(r.stereo, VerticalSegmentParams{});
  ASSERT_EQ(segments.process(r.pair.left, r.pair.right, 0.0), StereoStatus::kOk);
  LandmarkParams loose = testing::partition_landmark_params(),
                 strict = testing::partition_landmark_params();
  loose.min_length_similarity = 0.0;
  strict.min_length_similarity = 1.0;
  LandmarkExtractor a(r.stereo, loose), b(r.stereo, strict);
  a.detect_plane(disparity, origin_state(), r.plane, 0);
  b.detect_plane(disparity, origin_state(), r.plane, 0);
  const int n_loose = a.extract(disparity, segments, r.plane);
  const int n_strict = b.extract(disparity, segments, r.plane);
  EXPECT_EQ(a.stats().dissimilar, 0);
  EXPECT_GT(b.stats().dissimilar, 0);
  EXPECT_EQ(n_strict + b.stats().dissimilar, n_loose);
  for (const LandmarkCandidate& c : b.candidates()) {
    if (c.fate == CandidateFate::kLandmark) {
      EXPECT_EQ(c.length_similarity, 1.0);
    }
  }
}

// --- The store ---------------------------------------------------------------------------------

ExtractedLandmark landmark_at(Eigen::Vector2d world, int plane, double sigma) {
  ExtractedLandmark lm;
  lm.plane_index = plane;
  lm.world = world;
  lm.world_covariance = sigma * sigma * Eigen::Matrix2d::Identity();
  return lm;
}

TEST(LandmarkStore, FusesReObservationsKeepsHistoryAndStaysBounded) {
  LandmarkParams p;
  p.capacity = 2;
  p.history = 3;
  LandmarkMap map(p);
  const uint32_t a = map.observe(landmark_at({1.0, 2.0}, 0, 0.02), 10);
  ASSERT_NE(a, 0u);
  // The same landmark again: fused, its covariance shrinks.
  EXPECT_EQ(map.observe(landmark_at({1.01, 2.0}, 0, 0.02), 20), a);
  const Landmark* l = map.find(a);
  ASSERT_NE(l, nullptr);
  EXPECT_EQ(l->observations, 2);
  EXPECT_NEAR(l->world.x(), 1.005, 1e-9);
  EXPECT_LT(l->world_covariance.trace(), 2.0 * 0.02 * 0.02);
  // The same place on another plane is another landmark; a third does not fit.
  const uint32_t b = map.observe(landmark_at({1.0, 2.0}, 1, 0.02), 30);
  EXPECT_NE(b, a);
  EXPECT_EQ(map.observe(landmark_at({5.0, 5.0}, 0, 0.02), 40), 0u);
  EXPECT_EQ(map.dropped_full(), 1);
  EXPECT_EQ(map.size(), 2);
  // History: the newest three of four observations, oldest first.
  map.observe(landmark_at({1.0, 2.01}, 0, 0.02), 50);
  map.observe(landmark_at({1.0, 1.99}, 0, 0.02), 60);
  LandmarkObservation h[8];
  ASSERT_EQ(map.history(a, h), 3);
  EXPECT_EQ(h[0].timestamp_ns, 20);
  EXPECT_EQ(h[2].timestamp_ns, 60);
  EXPECT_EQ(map.find(a)->observations, 4);
  // Not finite: refused.
  EXPECT_EQ(map.observe(landmark_at({kNaN, 2.0}, 0, 0.02), 70), 0u);
  EXPECT_EQ(map.history(12345, h), 0);
  map.clear();
  EXPECT_EQ(map.size(), 0);
  EXPECT_EQ(map.find(a), nullptr);
}

TEST(LandmarkStore, TheLandmarksOfOnePairAreDistinctLinesEvenWithinTheGate) {
  // Two lines 3 cm apart on one plane, each known to 5 cm along it: within the gate of each
  // other, but seen in one pair they are two segments, so two landmarks.
  LandmarkMap map(LandmarkParams{});
  const ExtractedLandmark first[] = {landmark_at({1.0, 2.0}, 0, 0.05),
                                     landmark_at({1.0, 2.03}, 0, 0.05)};
  EXPECT_EQ(map.associate(first, 10), 0);
  uint32_t ids[2] = {0, 0};
  EXPECT_EQ(map.commit(first, 10, ids), 2);
  EXPECT_EQ(map.size(), 2);
  EXPECT_NE(ids[0], ids[1]);
  EXPECT_EQ(map.fused(), 0);
  // The same two lines in a later pair, a little moved and listed the other way round: each
  // fuses into its own stored landmark (nearest pairs first, one to one).
  const ExtractedLandmark second[] = {landmark_at({1.0, 2.031}, 0, 0.05),
                                      landmark_at({1.0, 1.999}, 0, 0.05)};
  EXPECT_EQ(map.associate(second, 20), 2);
  ASSERT_EQ(map.associated().size(), 2u);
  EXPECT_EQ(map.slots()[static_cast<size_t>(map.associated()[0])].id, ids[1]);
  EXPECT_EQ(map.slots()[static_cast<size_t>(map.associated()[1])].id, ids[0]);
  uint32_t again[2] = {0, 0};
  EXPECT_EQ(map.commit(second, 20, again), 2);
  EXPECT_EQ(again[0], ids[1]);
  EXPECT_EQ(again[1], ids[0]);
  EXPECT_EQ(map.size(), 2);
  EXPECT_EQ(map.fused(), 2);
  EXPECT_EQ(map.merged(), 0);  // seen together: never merged
  EXPECT_EQ(map.find(ids[0])->observations, 2);
  EXPECT_NEAR(map.find(ids[0])->world.y(), 1.9995, 1e-9);
  // Three in the next pair where two are stored: the nearer two pair, the third is new.
  const ExtractedLandmark third[] = {landmark_at({1.0, 2.06}, 0, 0.05),
                                     landmark_at({1.0, 2.0}, 0, 0.05),
                                     landmark_at({1.0, 2.03}, 0, 0.05)};
  EXPECT_EQ(map.associate(third, 30), 2);
  EXPECT_EQ(map.associated()[0], -1);
  EXPECT_EQ(map.commit(third, 30), 3);
  EXPECT_EQ(map.size(), 3);
  EXPECT_EQ(map.find(ids[0])->observations, 3);
  EXPECT_EQ(map.find(ids[1])->observations, 3);
  // A landmark of another plane at the same place is another landmark.
  EXPECT_NE(map.observe(landmark_at({1.0, 2.0}, 1, 0.05), 40), ids[0]);
  EXPECT_EQ(map.size(), 4);
}

TEST(LandmarkStore, ACopyOfAStoredLineMergesIntoItWithItsHistory) {
  // A (uncertain) and B were added from two pairs as two landmarks (chi^2 10 > 9.21); an
  // observation near B pulls B towards A, into A's gate: the same line stored twice, merged
  // into the one with more observations, the histories joined in time order.
  LandmarkParams p;
  p.history = 4;
  LandmarkMap map(p);
  const uint32_t a = map.observe(landmark_at({1.0, 1.0}, 0, 0.06), 10);
  const uint32_t b = map.observe(landmark_at({1.0, 1.2}, 0, 0.02), 20);
  ASSERT_NE(a, b);
  EXPECT_EQ(map.size(), 2);
  EXPECT_EQ(map.observe(landmark_at({1.0, 1.15}, 0, 0.02), 30), b);
  EXPECT_EQ(map.merged(), 1);
  EXPECT_EQ(map.size(), 1);
  EXPECT_EQ(map.find(a), nullptr);
  const Landmark* l = map.find(b);
  ASSERT_NE(l, nullptr);
  EXPECT_EQ(l->observations, 3);
  EXPECT_EQ(l->first_seen_ns, 10);
  EXPECT_EQ(l->last_seen_ns, 30);
  // Information-weighted: between A and B's fused 1.175, nearer B.
  EXPECT_GT(l->world.y(), 1.0);
  EXPECT_LT(l->world.y(), 1.175);
  EXPECT_GT(l->world.y(), 1.1);
  EXPECT_LT(l->world_covariance(1, 1), 0.5 * 0.02 * 0.02);
  LandmarkObservation h[8];
  ASSERT_EQ(map.history(b, h), 3);
  EXPECT_EQ(h[0].timestamp_ns, 10);
  EXPECT_EQ(h[1].timestamp_ns, 20);
  EXPECT_EQ(h[2].timestamp_ns, 30);
  // More than the ring holds: the newest four of five, oldest first.
  map.observe(landmark_at({1.0, 1.16}, 0, 0.02), 40);
  map.observe(landmark_at({1.0, 1.17}, 0, 0.02), 50);
  ASSERT_EQ(map.history(b, h), 4);
  EXPECT_EQ(h[0].timestamp_ns, 20);
  EXPECT_EQ(h[3].timestamp_ns, 50);
  EXPECT_EQ(map.find(b)->observations, 5);

  // The same, but A and B were seen in one pair: two lines, never merged.
  LandmarkMap apart(p);
  const ExtractedLandmark both[] = {landmark_at({1.0, 1.0}, 0, 0.06),
                                    landmark_at({1.0, 1.2}, 0, 0.02)};
  apart.associate(both, 10);
  apart.commit(both, 10);
  apart.observe(landmark_at({1.0, 1.15}, 0, 0.02), 30);
  EXPECT_EQ(apart.size(), 2);
  EXPECT_EQ(apart.merged(), 0);
}

}  // namespace
}  // namespace scooter::estimation
