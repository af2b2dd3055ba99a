// Benchmark of vertical-segment extraction + matching (estimation/vertical_segments.hpp) on
// the 640x480 ray-cast room of stereo_bench, and on a box room with long edges, beside
// cv::StereoBM (64 disparities, block 15, one thread) on the same images in the same run.
// Prints p50/p90 (thread CPU time) of each and the ratio at p50; goal <= 0.1 (issue 5).
//   build/dev/tests/bench/stereo/segments_bench [runs]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <vector>

#include "estimation/vertical_segments.hpp"
#include "tests/unit/estimation/segment_truth.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace {

using namespace scooter::estimation;

// The room of stereo_bench, unchanged, so the two programs' figures compare.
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

void run(const char* name, const testing::RenderedPair& pair, const StereoParams& params,
         int runs) {
  VerticalSegmentStereo stereo(params, VerticalSegmentParams{});
  VerticalSegmentExtractor extractor(params.camera, VerticalSegmentParams{});
  std::vector<VerticalSegment> segments;
  segments.reserve(static_cast<size_t>(VerticalSegmentParams{}.max_count));
  const cv::Ptr<cv::StereoBM> bm = cv::StereoBM::create(64, 15);
  cv::Mat dense(pair.left.size(), CV_16SC1);
  std::vector<double> whole, extract, reference;
  for (int i = 0; i < runs + 5; ++i) {
    const double a = time_ms([&] { stereo.process(pair.left, pair.right, 0.0); });
    const double b = time_ms([&] { bm->compute(pair.left, pair.right, dense); });
    const double c = time_ms([&] { extractor.extract(pair.right, segments); });
    if (i < 5) continue;  // warm-up
    whole.push_back(a);
    reference.push_back(b);
    extract.push_back(c);
  }
  const SegmentStats& st = stereo.stats();
  std::printf("%s: segments left %d, right %d, bands %d, matches %d\n", name, st.left_segments,
              st.right_segments, st.bands, st.matched);
  std::printf("  %-46s p50 %7.3f ms  p90 %7.3f ms\n", "cv::StereoBM (64 disp, block 15)",
              percentile(reference, 0.5), percentile(reference, 0.9));
  std::printf("  %-46s p50 %7.3f ms  p90 %7.3f ms\n", "vertical segments (both images + matching)",
              percentile(whole, 0.5), percentile(whole, 0.9));
  std::printf("  %-46s p50 %7.3f ms\n", "  of which extraction of one image",
              percentile(extract, 0.5));
  std::printf("  ratio segments / StereoBM at p50: %.3f; goal <= 0.1\n",
              percentile(whole, 0.5) / percentile(reference, 0.5));
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(5, std::atoi(argv[1])) : 200;
  cv::setNumThreads(1);
  StereoParams params;  // 640x480, f 500 px, baseline 0.12 m, 64 disparities
  std::printf("segments_bench: 640x480 ray-cast pairs, %d runs, one thread, thread CPU time\n",
              runs);
  run("stereo_bench room (textured)",
      testing::render(bench_room(params.camera_height_m), params.camera), params, runs);
  run("box room 1 (long edges)",
      testing::render(testing::box_room(1, params.camera_height_m), params.camera), params, runs);
  return 0;
}
