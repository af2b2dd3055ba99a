// The gaze.* configuration block: its defaults are the defaults of the structs it fills,
// and the values gaze cannot use are refused at load time with the key named.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "config/loader.hpp"
#include "planning/gaze/gaze_params.hpp"
#include "planning/gaze/observable_areas.hpp"
#include "planning/gaze/viewpoint_planner.hpp"

namespace scooter::planning {
namespace {

constexpr double kDeg = GazeParams::kDeg;

config::ConfigError error_of(const std::string& set) {
  try {
    config::load_config(config::ConfigSources{{}, true, {set}});
  } catch (const config::ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted " << set;
  return config::ConfigError("", 0, "", "");
}

TEST(GazeConfig, DefaultsAreTheStructDefaults) {
  const config::Config c = config::load_config(config::ConfigSources{{}, true, {}});
  const GazeParams g;
  EXPECT_EQ(gaze_policy_from_string(c.get_string("gaze.policy")), g.policy);
  EXPECT_NEAR(c.get_double("gaze.coarse_step_deg") * kDeg, g.coarse_step_rad, 1e-12);
  EXPECT_NEAR(c.get_double("gaze.fine_step_deg") * kDeg, g.fine_step_rad, 1e-12);
  EXPECT_EQ(c.get_int("gaze.max_candidates"), g.max_candidates);
  EXPECT_EQ(static_cast<std::size_t>(c.get_int("gaze.max_points")), g.max_points);
  EXPECT_DOUBLE_EQ(c.get_double("gaze.fov_margin_sigma"), g.fov_margin_sigma);
  EXPECT_EQ(c.get_bool("gaze.fuse_prior"), g.fuse_prior);
  EXPECT_DOUBLE_EQ(c.get_double("gaze.arc_nearby_m"), g.arc_nearby_m);
  EXPECT_DOUBLE_EQ(c.get_double("gaze.sweep_period_s"), g.sweep_period_s);
  EXPECT_NEAR(c.get_double("gaze.sweep_amplitude_deg") * kDeg, g.sweep_amplitude_rad, 1e-12);
  EXPECT_NEAR(c.get_double("head.pan_min_deg") * kDeg, g.pan_min_rad, 1e-12);
  EXPECT_NEAR(c.get_double("head.pan_max_deg") * kDeg, g.pan_max_rad, 1e-12);
  EXPECT_NEAR(c.get_double("head.max_rate_deg_s") * kDeg, g.max_rate_rad_s, 1e-12);
  const ObservableAreaParams a;
  EXPECT_NEAR(c.get_double("gaze.observable_tolerance_deg") * kDeg, a.tolerance_rad, 1e-12);
  EXPECT_EQ(c.get_int("gaze.bridge_viewpoints"), a.bridge_viewpoints);
  const ViewpointPlanParams v;
  EXPECT_DOUBLE_EQ(c.get_double("gaze.observation_interval_s"), v.observation_interval_s);
  EXPECT_DOUBLE_EQ(c.get_double("gaze.covariance_step_m"), v.covariance_step_m);
  EXPECT_EQ(c.get_bool("gaze.accumulate_covariance"), v.accumulate_covariance);
}

TEST(GazeConfig, FineStepNotBelowTheCoarseStepIsRefused) {
  const auto e = error_of("gaze.fine_step_deg=20");
  EXPECT_EQ(e.key(), "gaze.fine_step_deg");
  EXPECT_NE(std::string(e.what()).find("must be less than 'gaze.coarse_step_deg'"),
            std::string::npos)
      << e.what();
}

TEST(GazeConfig, UnknownPolicyIsRefusedWithTheChoices) {
  const auto e = error_of("gaze.policy=sideways");
  EXPECT_EQ(e.key(), "gaze.policy");
  EXPECT_NE(std::string(e.what()).find("planned, forward, sweep"), std::string::npos) << e.what();
}

}  // namespace
}  // namespace scooter::planning
