// The stereo stage on the shipped simulator worlds against their true surfaces: issue 5's
// accuracy bars (object points 1-6 m within 3 sigma, columns more than 20 cm off) with
// margins, and the distinctness margin's effect on the period-shifted phantoms of the lab.
// The full table is tests/bench/stereo/sim_stereo_accuracy (docs/results.md).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include "app/daemon_options.hpp"
#include "config/loader.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "sim/ground_truth.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

struct Tally {
  long points = 0;  // object points 1-6 m from the head
  long within_3_sigma = 0;
  long beyond_20cm = 0;
  double off() const { return static_cast<double>(beyond_20cm) / std::max(1L, points); }
  double consistent() const { return static_cast<double>(within_3_sigma) / std::max(1L, points); }
};

// As the bench does it: poses every 0.5 m along the teach route, pans -90..90 deg in 30 deg
// steps, exact pose and pan, every object point against the nearest true surface.
Tally measure(const std::string& world_name, int distinct_margin) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  app::DaemonOptions options = app::daemon_options(config);
  options.stereo.distinct_margin = distinct_margin;
  const World world = load_world(source_dir() + "/sim/worlds/" + world_name + ".toml");
  const GroundTruth truth(world, Phase::kTeach);
  StereoRenderer renderer(world, Phase::kTeach, camera_model(options.stereo));
  estimation::StereoPipeline pipeline(options.stereo);
  estimation::StereoObservation obs;
  pipeline.prepare(obs);
  cv::Mat left, right;
  Tally t;
  for (size_t i = 0; i + 1 < world.route.size(); ++i) {
    const Eigen::Vector2d a = world.route[i], b = world.route[i + 1];
    const double length = (b - a).norm();
    const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
    for (double s = 0.0; s < length; s += 0.5) {
      const Eigen::Vector2d at = a + (b - a) * (s / length);
      const Pose2 pose{at.x(), at.y(), heading};
      const Eigen::Rotation2Dd rot(heading);
      const Eigen::Vector2d head = at + rot * options.stereo.head_offset_m;
      for (int pan_deg = -90; pan_deg <= 90; pan_deg += 30) {
        const double pan = pan_deg * std::numbers::pi / 180.0;
        renderer.render(pose, pan, left, right);
        if (pipeline.process(left, right, pan, 0, obs) != estimation::StereoStatus::kOk) continue;
        for (const estimation::ObjectPoint& p : obs.points) {
          const Eigen::Vector2d w = at + rot * p.position;
          const double range = (w - head).norm();
          if (range < 1.0 || range >= 6.0) continue;
          const Eigen::Vector2d ray = (w - head) / range;
          const Eigen::Matrix2d cov =
              rot.toRotationMatrix() * p.covariance * rot.toRotationMatrix().transpose();
          const double e = truth.distance_to_surface(w);
          ++t.points;
          t.within_3_sigma += e <= 3.0 * std::sqrt(ray.dot(cov * ray));
          t.beyond_20cm += e > 0.20;
        }
      }
    }
  }
  return t;
}

TEST(StereoOnWorlds, PartitionMeetsTheColumnAndThreeSigmaBars) {
  const Tally t = measure("partition", estimation::StereoParams{}.distinct_margin);
  // Measured: 16930 points, 99.7 % within 3 sigma, 0.3 % beyond 20 cm.
  EXPECT_GT(t.points, 12000);
  EXPECT_GE(t.consistent(), 0.97);
  EXPECT_LE(t.off(), 0.01) << t.beyond_20cm << " of " << t.points << " columns beyond 20 cm";
}

TEST(StereoOnWorlds, DistinctnessMarginRemovesMostPeriodShiftedColumnsOnTheLab) {
  const Tally ratio_only = measure("lab", 0);
  const Tally with_margin = measure("lab", estimation::StereoParams{}.distinct_margin);
  // Measured: 1.9 % beyond 20 cm with the ratio alone, 1.0 % with the margin (5-6 m, where
  // 20 cm is a quarter pixel, makes half of the rest); 3 % fewer object points.
  EXPECT_LT(with_margin.off(), 0.65 * ratio_only.off())
      << with_margin.beyond_20cm << " of " << with_margin.points << " against "
      << ratio_only.beyond_20cm << " of " << ratio_only.points;
  EXPECT_LE(with_margin.off(), 0.015);
  EXPECT_GE(with_margin.consistent(), 0.97);
  EXPECT_GT(with_margin.points, ratio_only.points * 9 / 10);
}

}  // namespace
}  // namespace scooter::sim
