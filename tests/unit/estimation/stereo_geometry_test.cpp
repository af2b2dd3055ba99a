// Stereo geometry and uncertainty (Kidono, Miura, Shirai 2002, Eq. 2-4) and the range
// profile (Fig. 5), checked with numbers: projection round trips, the analytic Jacobian
// against central differences, the depth variance formula, binning and pan.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "estimation/object_points.hpp"
#include "estimation/range_profile.hpp"

namespace scooter::estimation {
namespace {

constexpr double kFocal = 500.0;
constexpr double kBaseline = 0.12;

// Image positions (relative to the principal point) of a head-frame point.
void project(const Eigen::Vector2d& head, double& xl, double& xr) {
  const double lateral = -head.y(), depth = head.x(), a = kBaseline / 2;
  xl = kFocal * (lateral + a) / depth;
  xr = kFocal * (lateral - a) / depth;
}

TEST(StereoGeometry, EquationTwoInvertsTheProjection) {
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(1.0, 0.0), Eigen::Vector2d(2.5, 0.8),
                                   Eigen::Vector2d(5.9, -1.7), Eigen::Vector2d(0.6, 0.3)}) {
    double xl = 0, xr = 0;
    project(p, xl, xr);
    const Eigen::Vector2d back = stereo_position(xl, xr, kFocal, kBaseline);
    EXPECT_NEAR(back.x(), p.x(), 1e-12);
    EXPECT_NEAR(back.y(), p.y(), 1e-12);
  }
}

TEST(StereoGeometry, AnalyticJacobianMatchesCentralDifferences) {
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(1.0, 0.2), Eigen::Vector2d(3.0, -1.1), Eigen::Vector2d(6.0, 2.0)}) {
    double xl = 0, xr = 0;
    project(p, xl, xr);
    const Eigen::Matrix2d analytic = stereo_position_jacobian(xl, xr, kFocal, kBaseline);
    const double h = 1e-4;
    Eigen::Matrix2d numeric;
    numeric.col(0) = (stereo_position(xl + h, xr, kFocal, kBaseline) -
                      stereo_position(xl - h, xr, kFocal, kBaseline)) /
                     (2 * h);
    numeric.col(1) = (stereo_position(xl, xr + h, kFocal, kBaseline) -
                      stereo_position(xl, xr - h, kFocal, kBaseline)) /
                     (2 * h);
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-6 * analytic.cwiseAbs().maxCoeff())
        << "analytic\n"
        << analytic << "\nnumeric\n"
        << numeric;
  }
}

TEST(StereoGeometry, DepthVarianceStraightAheadIsTheTextbookFormula) {
  // sigma_Z = Z^2 / (f B) * sigma_d with sigma_d^2 = 2 sigma^2 (Moon et al. Eq. 7).
  const double z = 4.0, sigma = 0.5;
  double xl = 0, xr = 0;
  project(Eigen::Vector2d(z, 0.0), xl, xr);
  const Eigen::Matrix2d cov = stereo_covariance(xl, xr, kFocal, kBaseline, sigma);
  const double sigma_z = z * z / (kFocal * kBaseline) * std::sqrt(2.0) * sigma;
  EXPECT_NEAR(std::sqrt(cov(0, 0)), sigma_z, 1e-9);
  EXPECT_NEAR(cov(0, 1), 0.0, 1e-12);
  EXPECT_GT(cov(1, 1), 0.0);
  EXPECT_LT(cov(1, 1), cov(0, 0));  // lateral much better than depth
}

StereoParams profile_params() {
  StereoParams p;
  p.head_offset_m = Eigen::Vector2d(0.3, -0.1);
  return p;
}

ObjectPoint point_at(const StereoParams& p, double pan, double bearing_head, double range) {
  ObjectPoint o;
  o.position = p.head_offset_m +
               Eigen::Rotation2Dd(pan).toRotationMatrix() *
                   Eigen::Vector2d(range * std::cos(bearing_head), range * std::sin(bearing_head));
  return o;
}

TEST(RangeProfile, EmptyDirectionsAreMaxRangeAndInvalid) {
  const StereoParams p = profile_params();
  RangeProfileBuilder builder(p);
  RangeProfile profile;
  builder.prepare(profile);
  builder.build({}, 0.0, profile);
  ASSERT_EQ(profile.range_m.size(), static_cast<size_t>(builder.bins()));
  for (size_t i = 0; i < profile.range_m.size(); ++i) {
    EXPECT_EQ(profile.range_m[i], 6.0);
    EXPECT_FALSE(profile.valid[i]);
  }
  EXPECT_EQ(profile.origin, p.head_offset_m);
}

TEST(RangeProfile, PointsLandInTheirBearingKeepingTheNearestAndFollowThePan) {
  const StereoParams p = profile_params();
  RangeProfileBuilder builder(p);
  // Default bins: as wide as the central column, so roughly one per column.
  EXPECT_GT(builder.bins(), p.camera.width * 8 / 10);
  EXPECT_LE(builder.bins(), p.camera.width);
  RangeProfile profile;
  builder.prepare(profile);
  const double pan = 0.4;
  std::vector<ObjectPoint> points = {point_at(p, pan, 0.2, 3.0), point_at(p, pan, 0.2, 2.0),
                                     point_at(p, pan, -0.3, 4.5), point_at(p, pan, 0.1, 7.0)};
  builder.build(points, pan, profile);
  int valid = 0;
  for (size_t i = 0; i < profile.valid.size(); ++i) {
    if (i > 0) {
      EXPECT_GT(profile.bearing_rad[i], profile.bearing_rad[i - 1]);
    }
    if (!profile.valid[i]) continue;
    ++valid;
    const double bearing = profile.bearing_rad[i] - pan;
    const double half_bin = (profile.bearing_rad[1] - profile.bearing_rad[0]) / 2;
    if (std::abs(bearing - 0.2) <= half_bin + 1e-9) {
      EXPECT_NEAR(profile.range_m[i], 2.0, 1e-9);
    } else {
      EXPECT_NEAR(bearing, -0.3, half_bin + 1e-9);
      EXPECT_NEAR(profile.range_m[i], 4.5, 1e-9);
    }
  }
  EXPECT_EQ(valid, 2);  // 7 m is beyond max range; 3 m hides behind 2 m
}

TEST(RangeProfile, ConfiguredBinCountSpansTheFieldOfView) {
  StereoParams p = profile_params();
  p.range_bins = 36;
  RangeProfileBuilder builder(p);
  EXPECT_EQ(builder.bins(), 36);
  const double half_fov = std::atan((p.camera.width / 2.0) / p.camera.focal_px);
  EXPECT_NEAR(builder.head_bearing(0), -half_fov + half_fov / 36, 0.01);
  EXPECT_NEAR(builder.head_bearing(35), half_fov - half_fov / 36, 0.01);
}

}  // namespace
}  // namespace scooter::estimation
