// Benchmark of the visual map (issue 10): the attention operator (edge density by integral
// image, local maxima; goal <= 3 ms on a 640x480 image) beside cv::goodFeaturesToTrack (Shi-Tomasi
// corners, the same count) on the same rendered images, and one localization (candidates,
// matching, pose per landmark, outlier rejection, merge) against a map trained on the 2 m x 2 m
// grid of the relocalize scenario, beside its peer: the attention operator and cv::matchTemplate
// of the same search windows with the same principal directions. One thread; the summary is thread
// CPU time, median of runs.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "estimation/attention.hpp"
#include "estimation/visual_map.hpp"
#include "sim/renderer.hpp"
#include "sim/world.hpp"
#include "tests/bench/bench_timing.hpp"

namespace {

namespace est = scooter::estimation;
namespace sim = scooter::sim;

struct Images {
  std::vector<cv::Mat> views;  // lab, along the relocalize square
  std::vector<est::TrainingImage> training;
};

Images render_lab() {
  const sim::World world = sim::load_world(SCOOTER_SOURCE_DIR "/sim/worlds/lab.toml");
  sim::RenderOptions ro;
  ro.noise_sigma = 2.0;
  sim::StereoRenderer renderer(world, sim::Phase::kTeach, sim::CameraModel{}, ro);
  Images im;
  cv::Mat left, right;
  for (int iy = 0; iy <= 10; ++iy) {
    for (int ix = 0; ix <= 10; ++ix) {
      const sim::Pose2 pose{0.8 + 0.2 * ix, 1.4 + 0.2 * iy, 0.0};
      renderer.render(pose, 0.0, left, right);
      im.training.push_back({left.clone(), {pose.x, pose.y}});
    }
  }
  for (int i = 0; i < 16; ++i) {
    renderer.render({0.9 + 0.11 * i, 1.5 + 0.12 * i, 0.0}, 0.0, left, right);
    im.views.push_back(left.clone());
  }
  return im;
}

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  const Images images = render_lab();
  const est::VisualMapParams params;  // the visual_map.* defaults
  est::AttentionParams ap = params.attention;
  ap.border_px = params.patch_px / 2 + params.search_px;
  est::AttentionOperator attention(ap, 640, 480);
  est::VisualMapParams vp = params;
  vp.attention = ap;
  est::VisualMap map(images.training, vp);

  const auto corners = [&](const cv::Mat& im, std::vector<cv::Point2f>& out) {
    cv::goodFeaturesToTrack(im, out, ap.max_candidates, 0.01, ap.suppression_px, cv::noArray(), 3);
  };
  benchmark::RegisterBenchmark("attention/lab_640x480", [&](benchmark::State& st) {
    size_t i = 0, n = 0;
    for (auto _ : st) {
      n = attention.detect(images.views[i++ % images.views.size()]).size();
      benchmark::DoNotOptimize(n);
    }
    st.counters["candidates"] = static_cast<double>(n);
  })->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("good_features_to_track/lab_640x480", [&](benchmark::State& st) {
    size_t i = 0;
    std::vector<cv::Point2f> out;
    for (auto _ : st) {
      corners(images.views[i++ % images.views.size()], out);
      benchmark::DoNotOptimize(out.data());
    }
    st.counters["corners"] = static_cast<double>(out.size());
  })->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("localize/lab", [&](benchmark::State& st) {
    size_t i = 0, matches = 0;
    for (auto _ : st) {
      const est::Localization loc = map.localize(images.views[i++ % images.views.size()]);
      matches = loc.matches.size();
      benchmark::DoNotOptimize(loc.estimate);
    }
    st.counters["matches"] = static_cast<double>(matches);
  })->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();

  std::vector<cv::Point2f> out;
  const int runs = 64;
  const double att = scooter::bench::median_cpu_ms(runs, [&](int i) {
    attention.detect(images.views[static_cast<size_t>(i) % images.views.size()]);
  });
  const double gftt = scooter::bench::median_cpu_ms(runs, [&](int i) {
    corners(images.views[static_cast<size_t>(i) % images.views.size()], out);
  });
  size_t matches = 0;
  const double loc = scooter::bench::median_cpu_ms(32, [&](int i) {
    matches =
        map.localize(images.views[static_cast<size_t>(i) % images.views.size()]).matches.size();
  });
  // The peer of the encoding: OpenCV's own correlation of the same search windows (each
  // candidate's (2 search + patch - 1)^2 region) with the same principal directions
  // (cv::matchTemplate, TM_CCORR, float), after the same attention operator.
  const Eigen::MatrixXd& u = map.subspace();
  std::vector<cv::Mat> directions;
  for (Eigen::Index d = 0; d < u.cols(); ++d) {
    cv::Mat k(params.patch_px, params.patch_px, CV_32F);
    for (int i = 0; i < params.patch_px * params.patch_px; ++i)
      k.at<float>(i / params.patch_px, i % params.patch_px) = static_cast<float>(u(i, d));
    directions.push_back(k);
  }
  const int side = 2 * params.search_px + params.patch_px;
  cv::Mat region_f, response;
  const double peer = scooter::bench::median_cpu_ms(32, [&](int i) {
    const cv::Mat& im = images.views[static_cast<size_t>(i) % images.views.size()];
    for (const est::Candidate& c : attention.detect(im)) {
      const cv::Rect r(c.x - side / 2, c.y - side / 2, side, side);
      if ((r & cv::Rect(0, 0, im.cols, im.rows)) != r) continue;
      im(r).convertTo(region_f, CV_32F);
      for (const cv::Mat& k : directions) {
        cv::matchTemplate(region_f, k, response, cv::TM_CCORR);
        benchmark::DoNotOptimize(response.data);
      }
    }
  });
  std::printf(
      "\nthread CPU time, median: attention %.2f ms (goal <= 3 ms), goodFeaturesToTrack "
      "%.2f ms, ratio attention / goodFeaturesToTrack %.2f\n",
      att, gftt, att / std::max(1e-9, gftt));
  std::printf(
      "localization against %d landmarks (%zu matched in the last image): %.2f ms (localize "
      "budget 5 ms)\npeer: attention + cv::matchTemplate of the same search windows with the "
      "%d principal directions %.2f ms, ratio localization / peer %.2f\n",
      map.stats().landmarks, matches, loc, static_cast<int>(u.cols()), peer,
      loc / std::max(1e-9, peer));
  return 0;
}
