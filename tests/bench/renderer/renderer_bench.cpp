// Renderer benchmark (issue 4: one 640x480 stereo pair in under 5 ms on one core). Usage:
// bench_renderer [SOURCE_DIR] [--wall]; times are thread CPU time unless --wall.
// Renders pairs at poses along each shipped world's route with a sweeping head and
// compares, in the same run and on one thread, with cv::remap of the same pair (what
// rectification costs) and cv::StereoBM on the rendered pair.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "sim/renderer.hpp"
#include "sim/world.hpp"
#include "tests/bench/bench_timing.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using scooter::sim::Pose2;

struct Stats {
  double min_ms = 0.0;
  double median_ms = 0.0;
  double mean_ms = 0.0;
  double p95_ms = 0.0;
};

bool g_cpu_time = true;

template <typename F>
Stats time_it(int runs, F&& f) {
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    if (g_cpu_time) {
      const double t0 = scooter::bench::thread_cpu_ms();
      f(i);
      ms.push_back(scooter::bench::thread_cpu_ms() - t0);
    } else {
      const auto t0 = Clock::now();
      f(i);
      ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
  }
  std::sort(ms.begin(), ms.end());
  double sum = 0.0;
  for (double m : ms) sum += m;
  return {ms.front(), ms[ms.size() / 2], sum / static_cast<double>(ms.size()),
          ms[std::min(ms.size() - 1, ms.size() * 95 / 100)]};
}

// Poses every few centimetres along the route, facing along each leg.
std::vector<Pose2> route_poses(const scooter::sim::World& w, int count) {
  double length = 0.0;
  for (size_t i = 1; i < w.route.size(); ++i) length += (w.route[i] - w.route[i - 1]).norm();
  std::vector<Pose2> poses;
  for (int k = 0; k < count; ++k) {
    double s = length * k / count;
    for (size_t i = 1; i < w.route.size(); ++i) {
      const Eigen::Vector2d d = w.route[i] - w.route[i - 1];
      if (s <= d.norm() || i + 1 == w.route.size()) {
        const Eigen::Vector2d p = w.route[i - 1] + std::min(s, d.norm()) * d.normalized();
        poses.push_back(Pose2{p.x(), p.y(), std::atan2(d.y(), d.x())});
        break;
      }
      s -= d.norm();
    }
  }
  return poses;
}

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // one core for everyone
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  std::string root = dir != nullptr ? dir : ".";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--wall") {
      g_cpu_time = false;
    } else {
      root = arg;
    }
  }
  constexpr int kRuns = 200;
  const scooter::sim::CameraModel cam;  // 640 x 480

  std::printf("renderer benchmark: %dx%d stereo pair, %d poses per world, one thread, %s\n",
              cam.width, cam.height, kRuns,
              g_cpu_time ? "thread CPU time (--wall for wall-clock time)" : "wall-clock time");
  double load[3] = {0.0, 0.0, 0.0};
  if (getloadavg(load, 3) > 0) {
    std::printf("load average %.1f (a busy machine inflates wall-clock figures and p95)\n",
                load[0]);
  }
  std::printf("%-17s %10s %10s %10s %10s %10s %11s %12s %10s\n", "world", "min", "p50", "mean",
              "p95", "remap p50", "BM p50", "render/remap", "render/BM");
  double worst = 0.0;
  for (const char* name : {"lab", "corridor", "partition", "exploration_room"}) {
    const auto world = scooter::sim::load_world(root + "/sim/worlds/" + name + ".toml");
    scooter::sim::StereoRenderer renderer(world, scooter::sim::Phase::kTeach, cam);
    const auto poses = route_poses(world, kRuns);
    cv::Mat left, right;
    renderer.render(poses[0], 0.0, left, right);  // warm-up (buffers)
    const Stats render = time_it(kRuns, [&](int i) {
      const double pan = 0.9 * std::sin(0.1 * i);
      renderer.render(poses[static_cast<size_t>(i)], pan, left, right);
    });

    // Peer 1: rectifying the same pair with float maps and bilinear interpolation.
    cv::Mat map_x(cam.height, cam.width, CV_32FC1), map_y(cam.height, cam.width, CV_32FC1);
    for (int v = 0; v < cam.height; ++v) {
      for (int u = 0; u < cam.width; ++u) {
        const double x = (u - cam.cx_px) / cam.focal_px;
        const double y = (v - cam.cy_px) / cam.focal_px;
        const double r2 = x * x + y * y;  // a mild radial distortion to undo
        map_x.at<float>(v, u) = static_cast<float>(cam.cx_px + cam.focal_px * x * (1 - 0.05 * r2));
        map_y.at<float>(v, u) = static_cast<float>(cam.cy_px + cam.focal_px * y * (1 - 0.05 * r2));
      }
    }
    cv::Mat rect_l, rect_r;
    const Stats remap = time_it(kRuns, [&](int) {
      cv::remap(left, rect_l, map_x, map_y, cv::INTER_LINEAR);
      cv::remap(right, rect_r, map_x, map_y, cv::INTER_LINEAR);
    });

    // Peer 2: dense block matching on the rendered pair.
    auto bm = cv::StereoBM::create(64, 15);
    cv::Mat disparity;
    const Stats stereo = time_it(kRuns / 4, [&](int) { bm->compute(left, right, disparity); });

    worst = std::max(worst, render.median_ms);
    std::printf("%-17s %7.3f ms %7.3f ms %7.3f ms %7.3f ms %7.3f ms %8.3f ms %11.2fx %9.3fx\n",
                name, render.min_ms, render.median_ms, render.mean_ms, render.p95_ms,
                remap.median_ms, stereo.median_ms, render.median_ms / remap.median_ms,
                render.median_ms / stereo.median_ms);
  }
  {
    // The same with pixel noise (sigma 2 grey levels) on: the cost of the noise pass.
    const auto world = scooter::sim::load_world(root + "/sim/worlds/lab.toml");
    scooter::sim::RenderOptions noisy;
    noisy.noise_sigma = 2.0;
    scooter::sim::StereoRenderer plain(world, scooter::sim::Phase::kTeach, cam);
    scooter::sim::StereoRenderer renderer(world, scooter::sim::Phase::kTeach, cam, noisy);
    const auto poses = route_poses(world, kRuns);
    cv::Mat left, right;
    // Interleaved, so that both see the same load on a shared machine.
    std::vector<double> t_without;
    std::vector<double> t_with;
    for (int i = 0; i < kRuns; ++i) {
      const auto& pose = poses[static_cast<size_t>(i)];
      t_without.push_back(time_it(1, [&](int) { plain.render(pose, 0.0, left, right); }).median_ms);
      t_with.push_back(time_it(1, [&](int) { renderer.render(pose, 0.0, left, right); }).median_ms);
    }
    std::sort(t_without.begin(), t_without.end());
    std::sort(t_with.begin(), t_with.end());
    const Stats without{t_without.front(), t_without[t_without.size() / 2], 0.0, 0.0};
    const Stats with{t_with.front(), t_with[t_with.size() / 2], 0.0, 0.0};
    std::printf("lab with pixel noise: p50 %.3f ms vs %.3f ms without (%.2fx)\n", with.median_ms,
                without.median_ms, with.median_ms / without.median_ms);
  }
  std::printf("budget: one pair in < 5 ms (median, one core): worst %.3f ms -> %s\n", worst,
              worst < 5.0 ? "met" : "NOT met");
  return 0;
}
