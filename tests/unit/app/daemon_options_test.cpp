// The daemon's options from the configuration: a stereo calibration file (issue 5 item 1)
// gives the rectified camera and the raw cameras' calibration; a bad one is a ConfigError
// naming the key and the file.
#include "app/daemon_options.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "config/config_error.hpp"
#include "config/loader.hpp"
#include "estimation/rectification.hpp"

namespace scooter::app {
namespace {

std::string temp_file(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("scooter_options_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

config::Config with(const std::vector<std::string>& overrides) {
  config::ConfigSources sources;
  sources.overrides = overrides;
  return config::load_config(sources);
}

estimation::StereoCalibration ideal(double focal, double baseline) {
  estimation::StereoCalibration c;
  c.M1 = (cv::Mat_<double>(3, 3) << focal, 0, 319.5, 0, focal, 239.5, 0, 0, 1);
  c.M2 = c.M1.clone();
  c.D1 = (cv::Mat_<double>(1, 5) << -0.05, 0.01, 0, 0, 0);
  c.D2 = c.D1.clone();
  c.R = cv::Mat::eye(3, 3, CV_64F);
  c.T = (cv::Mat_<double>(3, 1) << -baseline, 0, 0);
  c.image_size = {640, 480};
  return c;
}

TEST(DaemonOptions, WithoutACalibrationFileTheKeysAreTheRectifiedCamera) {
  const DaemonOptions o = daemon_options(with({"stereo.focal_px=480", "stereo.baseline_m=0.1"}));
  EXPECT_FALSE(o.calibration.has_value());
  EXPECT_DOUBLE_EQ(o.stereo.camera.focal_px, 480.0);
  EXPECT_DOUBLE_EQ(o.stereo.camera.baseline_m, 0.1);
}

TEST(DaemonOptions, ACalibrationFileGivesTheRawCamerasAndTheRectifiedModel) {
  const std::string file = temp_file("calib.yml");
  estimation::save_stereo_calibration(file, ideal(530.0, 0.15));
  const DaemonOptions o =
      daemon_options(with({"stereo.calibration_file=" + file, "stereo.baseline_m=0.1"}));
  std::filesystem::remove(file);
  ASSERT_TRUE(o.calibration.has_value());
  // The file wins over the keys: its baseline, a focal length near its own after rectifying.
  EXPECT_NEAR(o.stereo.camera.baseline_m, 0.15, 1e-6);
  EXPECT_NEAR(o.stereo.camera.focal_px, 530.0, 30.0);
  EXPECT_EQ(o.stereo.camera.width, 640);
  EXPECT_EQ(o.stereo.camera.height, 480);
}

TEST(DaemonOptions, AMissingOrBadCalibrationFileIsAConfigErrorNamingKeyAndFile) {
  const std::string missing = temp_file("missing.yml");
  try {
    daemon_options(with({"stereo.calibration_file=" + missing}));
    FAIL() << "a missing calibration file was accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("stereo.calibration_file"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string bad = temp_file("bad.yml");
  std::ofstream(bad) << "%YAML:1.0\n---\nM1: [1, 2, 3]\n";
  try {
    daemon_options(with({"stereo.calibration_file=" + bad}));
    FAIL() << "a calibration file without its matrices was accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
  std::filesystem::remove(bad);
}

TEST(DaemonOptions, TheSegmentKeysReachTheVerticalSegmentParameters) {
  const DaemonOptions o = daemon_options(
      with({"stereo.segment_min_length_px=33", "stereo.segment_min_length_similarity=0.8",
            "motion.pan_stddev_deg=1.0"}));
  EXPECT_EQ(o.segments.min_length_px, 33);
  EXPECT_DOUBLE_EQ(o.segments.min_length_similarity, 0.8);
  EXPECT_NEAR(o.segments.pan_sigma_rad, 0.0174533, 1e-6);
  EXPECT_NO_THROW(o.segments.validate());
}

// Issue 9: the landmarks.* keys reach the tracker, the reference planes of the repeat plan and
// the loop's schedule; landmarks are off unless asked for.
TEST(DaemonOptions, TheLandmarkKeysReachTheTrackerAndTheRepeatPlan) {
  const DaemonOptions off = daemon_options(with({}));
  EXPECT_FALSE(off.landmarks.enabled);
  EXPECT_FALSE(off.repeat.reference_planes);
  const DaemonOptions o = daemon_options(
      with({"landmarks.enabled=true", "landmarks.fuse_gate_chi2=20", "landmarks.capacity=64",
            "landmarks.dense_block_size=21", "landmarks.update_interval_s=0.5",
            "landmarks.min_remaining_ms=2.5", "landmarks.plane_min_points=30"}));
  EXPECT_TRUE(o.landmarks.enabled);
  EXPECT_TRUE(o.repeat.reference_planes);
  EXPECT_DOUBLE_EQ(o.landmarks.tracker.fuse_gate_chi2, 20.0);
  EXPECT_EQ(o.landmarks.tracker.landmarks.capacity, 64);
  EXPECT_EQ(o.landmarks.tracker.landmarks.block_size, 21);
  EXPECT_EQ(o.landmarks.tracker.dense.block_size, 21);  // one StereoBM for both
  EXPECT_DOUBLE_EQ(o.landmarks.update_interval_s, 0.5);
  EXPECT_EQ(o.landmarks.min_remaining_ns, 2'500'000);
  EXPECT_EQ(o.repeat.planes.min_points, 30);
  EXPECT_NO_THROW(o.landmarks.tracker.validate());
}

// Issue 8's memory budget: the viewpoint history's id store follows the map's capacity.
TEST(DaemonOptions, TheHistoryIdStoreIsSizedFromTheMapCapacity) {
  const DaemonOptions defaults = daemon_options(with({}));
  EXPECT_EQ(defaults.viewpoints.capacity, 20'000u);
  EXPECT_EQ(defaults.viewpoints.id_capacity, 100'000u * 20u);
  const DaemonOptions small = daemon_options(
      with({"map.capacity=5000", "map.history_ids_per_point=40", "map.history_viewpoints=300"}));
  EXPECT_EQ(small.viewpoints.capacity, 300u);
  EXPECT_EQ(small.viewpoints.id_capacity, 5000u * 40u);
  // Never more than every viewpoint listing as many points as one observation may.
  const DaemonOptions few = daemon_options(with(
      {"map.capacity=1000000", "map.history_ids_per_point=100", "map.history_viewpoints=100"}));
  EXPECT_EQ(few.viewpoints.id_capacity, 100u * few.map.max_points_per_observation);
  try {
    daemon_options(with({"map.capacity=10000000", "map.history_ids_per_point=1000",
                         "map.history_viewpoints=10000000"}));
    FAIL() << "2e10 ids accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("map.history_ids_per_point"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("expected at most 2147483648"), std::string::npos)
        << e.what();
  }
}

// Sec. 5 (issue 9 item 7): the landmarks.* rule keys onto the rule and edge-gaze parameters,
// and gaze.policy = landmarks without landmarks is refused with the key named.
TEST(DaemonOptions, TheLandmarkRulesAndTheEdgeGazePolicyComeFromTheirKeys) {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const DaemonOptions o = daemon_options(
      with({"landmarks.enabled=true", "gaze.policy=landmarks", "landmarks.stop_and_go=true",
            "landmarks.extract_edge_distance_m=2", "landmarks.extract_gaze_angle_deg=30",
            "landmarks.stop_min_travel_m=0.5", "landmarks.stop_timeout_s=3",
            "landmarks.gaze_margin_px=12", "landmarks.gaze_settle_deg=4", "head.pan_max_deg=80"}));
  EXPECT_EQ(o.repeat.gaze.policy, planning::GazePolicy::kLandmarks);
  EXPECT_TRUE(o.landmarks.rules.stop_and_go);
  EXPECT_DOUBLE_EQ(o.landmarks.rules.extract_edge_distance_m, 2.0);
  EXPECT_NEAR(o.landmarks.rules.extract_gaze_angle_rad, 30.0 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(o.landmarks.rules.stop_min_travel_m, 0.5);
  EXPECT_DOUBLE_EQ(o.landmarks.rules.stop_timeout_s, 3.0);
  EXPECT_NEAR(o.landmarks.rules.settle_rad, 4.0 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(o.landmarks.edge_gaze.margin_px, 12.0);
  EXPECT_NEAR(o.landmarks.edge_gaze.pan_max_rad, 80.0 * kDeg, 1e-12);
  const DaemonOptions d = daemon_options(with({}));
  EXPECT_FALSE(d.landmarks.rules.stop_and_go);
  EXPECT_DOUBLE_EQ(d.landmarks.rules.extract_edge_distance_m, 1.5);
  EXPECT_NEAR(d.landmarks.rules.extract_gaze_angle_rad, 25.0 * kDeg, 1e-12);
  try {
    daemon_options(with({"gaze.policy=landmarks"}));
    FAIL() << "the landmarks gaze accepted without landmarks";
  } catch (const config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("gaze.policy"), std::string::npos) << what;
    EXPECT_NE(what.find("expected landmarks.enabled = true"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace scooter::app
