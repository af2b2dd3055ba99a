// Benchmark of the whole stereo stage (edge points, matching, object points, range
// profile) on a 640x480 ray-cast pair, beside cv::StereoBM (64 disparities, block 15, one
// thread) on the same images in the same run. Prints p50/p90 of each and the ratio.
//   build/dev/tests/bench/stereo/stereo_bench [runs]
// Environment (to measure one lever at a time): STEREO_EDGE_THRESHOLD=N, STEREO_ROW_STEP=N,
// STEREO_CHECK_UNUSED=1 (left-right check also for matches that cannot vote).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <random>
#include <vector>

#include "estimation/stereo_pipeline.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace {

using namespace scooter::estimation;

testing::Scene bench_room(double camera_height) {
  testing::Scene s;
  s.planes.push_back(testing::vertical_wall(-4.0, 5.0, 4.0, 5.8, camera_height, 2.4, 11));
  s.planes.push_back(testing::vertical_wall(-2.2, 0.5, -2.2, 8.0, camera_height, 2.4, 12));
  s.planes.push_back(testing::vertical_wall(-0.6, 2.0, 0.3, 2.1, camera_height, 0.9, 13));
  s.planes.push_back(testing::vertical_wall(0.8, 3.2, 1.6, 3.0, camera_height, 1.4, 14));
  s.planes.push_back(testing::floor_plane(camera_height, 19));
  for (auto& plane : s.planes) plane.contrast = 0.5;
  return s;
}

constexpr const char* kLevelNames[] = {"scalar", "AVX2"};

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

// Thread CPU time: on a shared machine wall time mostly measures the other processes;
// both contenders are timed the same way, so the ratio stays fair.
double thread_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

template <typename F>
double time_ms(F&& f) {
  const double t0 = thread_ms();
  f();
  return thread_ms() - t0;
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(5, std::atoi(argv[1])) : 200;
  cv::setNumThreads(1);
  StereoParams params;  // 640x480, f 500 px, baseline 0.12 m, 64 disparities
  if (const char* t = std::getenv("STEREO_EDGE_THRESHOLD")) params.edge_threshold = std::atoi(t);
  // The levers of docs/performance.md, to measure them one by one against the defaults.
  if (const char* t = std::getenv("STEREO_ROW_STEP")) params.feature_row_step = std::atoi(t);
  if (std::getenv("STEREO_CHECK_UNUSED") != nullptr) params.check_unused_matches = true;
  const testing::RenderedPair pair =
      testing::render(bench_room(params.camera_height_m), params.camera);

  StereoPipeline pipeline(params);
  StereoObservation obs;
  pipeline.prepare(obs);
  StereoParams no_lr = params;
  no_lr.left_right_check = false;
  StereoPipeline pipeline_no_lr(no_lr);
  StereoObservation obs_no_lr;
  pipeline_no_lr.prepare(obs_no_lr);
  EdgeStereoMatcher matcher_only(params);
  const cv::Ptr<cv::StereoBM> bm = cv::StereoBM::create(64, 15);
  cv::Mat dense(pair.left.size(), CV_16SC1);

  std::vector<double> stage, stage_no_lr, matcher, rest, reference;
  for (int i = 0; i < runs + 5; ++i) {
    const double a = time_ms([&] { pipeline.process(pair.left, pair.right, 0.0, i, obs); });
    const double b = time_ms([&] { bm->compute(pair.left, pair.right, dense); });
    const double c =
        time_ms([&] { pipeline_no_lr.process(pair.left, pair.right, 0.0, i, obs_no_lr); });
    const double d = time_ms([&] { matcher_only.match(pair.left, pair.right); });
    if (i < 5) continue;  // warm-up
    stage.push_back(a);
    reference.push_back(b);
    stage_no_lr.push_back(c);
    matcher.push_back(d);
    rest.push_back(a - d);
  }
  const auto& st = pipeline.matcher().stats();
  std::printf(
      "stereo_bench: 640x480 ray-cast room, %d runs, one thread, thread CPU time, %s, edge "
      "threshold %d, feature row step %d, unused matches %s\n",
      runs, kLevelNames[static_cast<int>(pipeline.matcher().simd_level())], params.edge_threshold,
      params.feature_row_step, params.check_unused_matches ? "checked" : "unchecked");
  const auto& op = pipeline.extractor().stats();
  std::printf(
      "  features %d, matches %d (left-right check skipped for %d that cannot vote), "
      "object points %zu, profile bins %zu\n",
      st.features, st.matched, st.unchecked_unused, obs.points.size(), obs.profile.range_m.size());
  std::printf("  matches voting %d, floor %d, ceiling %d, beyond range %d\n", op.used, op.floor,
              op.ceiling, op.beyond_range);
  std::printf("  %-44s p50 %7.3f ms  p90 %7.3f ms\n", "cv::StereoBM (64 disp, block 15)",
              percentile(reference, 0.5), percentile(reference, 0.9));
  std::printf("  %-44s p50 %7.3f ms  p90 %7.3f ms\n", "stereo stage (LR check on, default)",
              percentile(stage, 0.5), percentile(stage, 0.9));
  std::printf("  %-44s p50 %7.3f ms  p90 %7.3f ms\n", "  of which edge matching",
              percentile(matcher, 0.5), percentile(matcher, 0.9));
  std::printf("  %-44s p50 %7.3f ms\n", "  object points + range profile (difference)",
              percentile(rest, 0.5));
  std::printf("  %-44s p50 %7.3f ms  p90 %7.3f ms\n", "stereo stage (LR check off)",
              percentile(stage_no_lr, 0.5), percentile(stage_no_lr, 0.9));
  std::printf("  ratio stage / StereoBM at p50: %.3f (LR on), %.3f (LR off); goal <= 0.2\n",
              percentile(stage, 0.5) / percentile(reference, 0.5),
              percentile(stage_no_lr, 0.5) / percentile(reference, 0.5));
  return 0;
}
