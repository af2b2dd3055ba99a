// Time of the landmark work at 640x480 (issue 9) beside cv::StereoBM (64 disparities, block
// 15, one thread) on the same pair in the same run: the partition world's pair from its start,
// the map taught along its route (landmark_setup.hpp). Timed: ranking the reference planes,
// plane detection with its boundary edges (sec. 3.1-3.2) and landmark extraction (sec.
// 3.3-4.2) on the dense disparity and the matched segments the stage already has, and the
// dense disparity itself (DenseDisparity, our block-matching SAD, same disparities and block);
// the segments are the stereo stage's (segments_bench). Prints p50/p90 of thread CPU time and
// the ratios to StereoBM at p50.
//   build/dev/tests/bench/landmarks/landmark_bench [runs]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "tests/bench/landmarks/landmark_setup.hpp"

using namespace scooter;

namespace {

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

double thread_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(5, std::atoi(argv[1])) : 50;
  cv::setNumThreads(1);
  const config::Config config = config::load_config(config::ConfigSources{});
  const app::DaemonOptions options = app::daemon_options(config);
  const estimation::StereoParams& stereo = options.stereo;
  const estimation::LandmarkParams params = bench::landmark_params(config);
  const sim::World world =
      sim::load_world(std::string(SCOOTER_SOURCE_ROOT) + "/sim/worlds/partition.toml");
  sim::StereoRenderer renderer(world, sim::Phase::kTeach, sim::camera_model(stereo));
  estimation::ObjectMap map(options.map);
  bench::teach_map(world, options, renderer, map);
  const auto planes = estimation::fit_reference_planes(map, bench::reference_plane_params(config));

  cv::Mat left, right;
  const sim::Pose2 start = world.start;
  renderer.render(start, 0.0, left, right);
  estimation::RobotState state;
  state.mean << start.x, start.y, start.theta, 0.0;
  state.covariance = Eigen::Vector4d(9e-4, 9e-4, 3e-4, 1e-5).asDiagonal();

  const cv::Ptr<cv::StereoBM> bm = cv::StereoBM::create(64, 15);
  estimation::DenseDisparity dense(bench::dense_params(config), stereo.camera.width,
                                   stereo.camera.height);
  estimation::VerticalSegmentStereo segments(stereo, options.segments);
  estimation::LandmarkExtractor extractor(stereo, params);
  cv::Mat peer;
  const cv::Mat& disparity = dense.compute(left, right);
  segments.process(left, right, 0.0);

  std::vector<double> bm_ms, dense_ms, landmark_ms;
  int landmarks = 0, detected = 0;
  for (int i = 0; i < runs; ++i) {
    double t0 = thread_ms();
    bm->compute(left, right, peer);
    bm_ms.push_back(thread_ms() - t0);
    t0 = thread_ms();
    dense.compute(left, right);
    dense_ms.push_back(thread_ms() - t0);
    t0 = thread_ms();
    int order[8];
    const int ranked = estimation::rank_reference_planes(planes, state, stereo, params, order);
    landmarks = 0;
    detected = -1;
    for (int r = 0; r < ranked && detected < 0; ++r) {
      const auto& plane = planes[static_cast<size_t>(order[r])];
      if (extractor.detect_plane(disparity, state, plane, order[r]).status !=
          estimation::PlaneStatus::kOk)
        continue;
      detected = order[r];
      landmarks = extractor.extract(disparity, segments, plane);
    }
    landmark_ms.push_back(thread_ms() - t0);
  }
  std::printf(
      "partition start pair 640x480, %zu reference planes, plane %d, %d landmarks, %d runs\n",
      planes.size(), detected, landmarks, runs);
  // How close our disparity is to StereoBM's on this pair (the last runs of both).
  long both = 0, equal = 0, within = 0, ours_only = 0, peer_only = 0;
  for (int y = 0; y < peer.rows; ++y) {
    for (int x = 0; x < peer.cols; ++x) {
      const int v = disparity.at<int16_t>(y, x), w = peer.at<int16_t>(y, x);
      if (v > 0 && w > 0) {
        ++both;
        equal += v == w ? 1 : 0;
        within += std::abs(v - w) <= 16 ? 1 : 0;
      } else {
        ours_only += v > 0 ? 1 : 0;
        peer_only += w > 0 ? 1 : 0;
      }
    }
  }
  std::printf(
      "valid in both %ld: equal %.1f %%, within 1 px %.1f %%; valid only ours %ld, only StereoBM "
      "%ld\n",
      both, 100.0 * equal / std::max(1L, both), 100.0 * within / std::max(1L, both), ours_only,
      peer_only);
  std::printf("cv::StereoBM (64, 15)              p50 %6.2f ms  p90 %6.2f ms\n",
              percentile(bm_ms, 0.5), percentile(bm_ms, 0.9));
  std::printf("DenseDisparity (%d, %d)            p50 %6.2f ms  p90 %6.2f ms  ratio %.3f\n",
              bench::dense_params(config).num_disparities, bench::dense_params(config).block_size,
              percentile(dense_ms, 0.5), percentile(dense_ms, 0.9),
              percentile(dense_ms, 0.5) / percentile(bm_ms, 0.5));
  std::printf("landmarks (rank, plane, edges, extract) p50 %6.2f ms  p90 %6.2f ms  ratio %.3f\n",
              percentile(landmark_ms, 0.5), percentile(landmark_ms, 0.9),
              percentile(landmark_ms, 0.5) / percentile(bm_ms, 0.5));
  return 0;
}
