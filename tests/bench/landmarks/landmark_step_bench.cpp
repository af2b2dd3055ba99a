// The whole landmark step of the localize stage per pair (issue 9, Performance: within the
// 5 ms localize budget at 640x480, p99): LandmarkTracker::update as Daemon::fuse_landmarks runs
// it (vertical segments, the dense disparity, reference planes, boundary edges, extraction,
// association, EKF, store), with the dense disparity of the whole image against only the
// columns the tried planes need (LandmarkTrackerParams::dense_roi), beside cv::StereoBM (64
// disparities, block 15, one thread) on the same pairs in the same run. The pairs: every
// 0.25 m of a world's teach route at pans -30, 0, 30 deg, rendered at the exact pose, with the
// reference planes of a map taught along the route (landmark_setup.hpp); the state for each
// pair is the true pose with the covariance of a repeat run. Each of the three is timed on
// every pair in turn (thread CPU time); p50/p99 over the pairs and repetitions. Both trackers
// see the same pairs and states, and must give the same landmarks (checked, printed; exit 1 if
// not). "ROI px": pixels matched per pair, a lattice pixel of the line fit counted once.
//   build/dev/tests/bench/landmarks/landmark_step_bench [repetitions] [world ...]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "estimation/landmark_localizer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "tests/bench/bench_timing.hpp"
#include "tests/bench/landmarks/landmark_setup.hpp"

using namespace scooter;

namespace {

constexpr double kLocalizeBudgetMs = 5.0;  // DESIGN.md sec. 3, stages.localize_ms

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;
  std::vector<std::string> worlds;
  for (int i = 2; i < argc; ++i) worlds.emplace_back(argv[i]);
  if (worlds.empty()) worlds = {"partition", "lab"};
  cv::setNumThreads(1);
  const config::Config config = config::load_config(config::ConfigSources{});
  const app::DaemonOptions options = app::daemon_options(config);
  const estimation::StereoParams& stereo = options.stereo;
  const double pixels_per_pair = double(stereo.camera.width) * stereo.camera.height;
  std::printf("landmark step per pair, %dx%d, thread CPU time, localize budget %.1f ms\n",
              stereo.camera.width, stereo.camera.height, kLocalizeBudgetMs);
  std::printf("%-10s %5s %6s %9s | %-15s | %-15s | %-15s | %7s %7s | %-15s | %-13s | %s\n", "world",
              "pairs", "planes", "landmarks", "StereoBM p50/p99", "full p50/p99", "ROI p50/p99",
              "ROI/BM", "p99/5ms", "segments p50/99", "ROI px % 50/99", "same");
  bool all_same = true;
  for (const std::string& name : worlds) {
    const sim::World world =
        sim::load_world(std::string(SCOOTER_SOURCE_ROOT) + "/sim/worlds/" + name + ".toml");
    sim::StereoRenderer teach(world, sim::Phase::kTeach, sim::camera_model(stereo));
    estimation::ObjectMap map(options.map);
    bench::teach_map(world, options, teach, map);
    const auto planes =
        estimation::fit_reference_planes(map, bench::reference_plane_params(config));
    sim::StereoRenderer renderer(world, sim::Phase::kRepeat, sim::camera_model(stereo));

    estimation::LandmarkTrackerParams full_params = options.landmarks.tracker;
    full_params.dense_roi = false;
    estimation::LandmarkTrackerParams roi_params = options.landmarks.tracker;
    roi_params.dense_roi = true;
    estimation::LandmarkTracker full(stereo, options.segments, full_params);
    estimation::LandmarkTracker roi(stereo, options.segments, roi_params);
    const cv::Ptr<cv::StereoBM> bm = cv::StereoBM::create(64, 15);
    cv::Mat left, right, peer;
    std::vector<double> bm_ms, full_ms, roi_ms, seg_ms, roi_px;
    estimation::VerticalSegmentStereo segments(stereo, options.segments);
    bool same = true;
    uint64_t pairs = 0;
    for (int rep = 0; rep < reps; ++rep) {
      full.reset();
      roi.reset();
      int64_t t_ns = 0;
      for (const sim::Pose2& pose : sim::route_poses(world, 0.25)) {
        for (const double pan_deg : {-30.0, 0.0, 30.0}) {
          const double pan = pan_deg * std::numbers::pi / 180.0;
          renderer.render(pose, pan, left, right);
          estimation::RobotState a;
          a.mean << pose.x, pose.y, pose.theta, pan;
          a.covariance = Eigen::Vector4d(9e-4, 9e-4, 3e-4, 1e-5).asDiagonal();
          estimation::RobotState b = a;
          t_ns += 50'000'000;
          double t0 = bench::thread_cpu_ms();
          bm->compute(left, right, peer);
          bm_ms.push_back(bench::thread_cpu_ms() - t0);
          t0 = bench::thread_cpu_ms();
          const int used_full = full.update(left, right, pan, t_ns, planes, a);
          full_ms.push_back(bench::thread_cpu_ms() - t0);
          const uint64_t px_before = roi.stats().dense_pixels;
          t0 = bench::thread_cpu_ms();
          const int used_roi = roi.update(left, right, pan, t_ns, planes, b);
          roi_ms.push_back(bench::thread_cpu_ms() - t0);
          roi_px.push_back(100.0 * double(roi.stats().dense_pixels - px_before) / pixels_per_pair);
          t0 = bench::thread_cpu_ms();
          segments.process(left, right, pan);  // what the tracker's segments cost alone
          seg_ms.push_back(bench::thread_cpu_ms() - t0);
          same = same && used_full == used_roi && a.mean == b.mean &&
                 a.covariance == b.covariance && full.last_plane() == roi.last_plane();
          ++pairs;
        }
      }
      const auto& fs = full.stats();
      const auto& rs = roi.stats();
      same = same && fs.extracted == rs.extracted && fs.reobserved == rs.reobserved &&
             fs.used == rs.used && full.store().size() == roi.store().size();
    }
    all_same = all_same && same;
    std::printf(
        "%-10s %5llu %6llu %9llu | %6.2f / %6.2f | %6.2f / %6.2f | %6.2f / %6.2f | %7.3f %7.2f | "
        "%6.2f / %6.2f | %5.1f / %5.1f | %s\n",
        name.c_str(), static_cast<unsigned long long>(pairs / static_cast<uint64_t>(reps)),
        static_cast<unsigned long long>(roi.stats().planes),
        static_cast<unsigned long long>(roi.stats().extracted), bench::percentile(bm_ms, 0.5),
        bench::percentile(bm_ms, 0.99), bench::percentile(full_ms, 0.5),
        bench::percentile(full_ms, 0.99), bench::percentile(roi_ms, 0.5),
        bench::percentile(roi_ms, 0.99),
        bench::percentile(roi_ms, 0.5) / bench::percentile(bm_ms, 0.5),
        bench::percentile(roi_ms, 0.99) / kLocalizeBudgetMs, bench::percentile(seg_ms, 0.5),
        bench::percentile(seg_ms, 0.99), bench::percentile(roi_px, 0.5),
        bench::percentile(roi_px, 0.99), same ? "yes" : "NO");
  }
  std::printf(
      "(planes, landmarks: of the last repetition; ROI px: dense pixels matched per pair "
      "with a plane ranked, of the image)\n");
  return all_same ? 0 : 1;
}
