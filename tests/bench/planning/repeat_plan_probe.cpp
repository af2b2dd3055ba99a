// Diagnostic: plans on the repeat grid of a saved teach map (scooter-sim --map FILE) from the
// world's start to its goal, prints the planner's status and statistics, and draws the grid
// (occupied, enlarged, unknown), the taught path, the search tree and the path into a PNG.
// Usage: repeat_plan_probe WORLD.toml MAP.bin [CONFIG.toml] [OUT.png] [--set K=V ...]
#include <cmath>
#include <cstdio>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "app/daemon_options.hpp"
#include "app/repeat_plan.hpp"
#include "config/loader.hpp"
#include "estimation/map_file.hpp"
#include "rt/atomic_file.hpp"
#include "sim/world.hpp"

namespace pl = scooter::planning;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s WORLD.toml MAP.bin [CONFIG.toml] [OUT.png] [--set K=V]...\n",
                 argv[0]);
    return 2;
  }
  try {
    std::vector<std::string> positional, overrides;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--set" && i + 1 < argc) {
        overrides.emplace_back(argv[++i]);
      } else {
        positional.push_back(a);
      }
    }
    const scooter::sim::World world = scooter::sim::load_world(positional.at(0));
    const std::vector<uint8_t> bytes = scooter::rt::read_file(positional.at(1));
    const scooter::estimation::MapContents contents =
        scooter::estimation::decode_map(bytes, positional.at(1));
    scooter::config::ConfigSources sources;
    if (positional.size() > 2) sources.file = positional[2];
    sources.overrides = overrides;
    const scooter::app::DaemonOptions o =
        scooter::app::daemon_options(scooter::config::load_config(sources));
    const scooter::app::RepeatPlan plan(contents, o.map, o.viewpoints, o.stereo, o.repeat);
    const pl::GridMap& grid = plan.grid();
    pl::Planner planner(grid, o.repeat.planner);
    const pl::Pose2 start{world.start.x, world.start.y, world.start.theta};
    const pl::Goal goal{world.goal.x(), world.goal.y(), std::nullopt};
    const pl::PlanResult r = planner.plan(start, goal);
    std::printf(
        "%s: grid %d x %d (%zu cells), status %s, expansions %zu, analytic %zu, shortcuts %zu, "
        "search %.2f m, path %.2f m in %zu segments, %.2f ms\n",
        world.name.c_str(), grid.nx(), grid.ny(), grid.cells(), pl::plan_status_name(r.status),
        r.stats.expansions, r.stats.analytic_attempts, r.stats.shortcuts, r.stats.search_length_m,
        r.path.length(), r.path.size(), r.stats.time_ms);
    std::printf(
        "start excess %.3f (escape %.3f), goal best excess over 72 headings %.3f\n",
        planner.footprint_excess(start), planner.footprint_excess(start, true), [&] {
          double best = -1e9;
          for (int k = 0; k < 72; ++k)
            best = std::max(best, planner.footprint_excess({goal.x, goal.y, k * 2.0 * M_PI / 72}));
          return best;
        }());
    // Taught path: the worst excess of its poses (body heading = taught heading).
    double worst = 1e9;
    for (const auto& p : contents.path) {
      worst = std::min(worst, planner.footprint_excess({p.pose.x(), p.pose.y(), p.pose.z()}));
    }
    std::printf("map points in the swept area (left out): %zu\n", plan.points_in_swept_area());
    if (!contents.path.empty()) {
      const auto& e = contents.path.back().pose;
      std::printf("taught end (%.3f %.3f %.1f deg): excess %.3f\n", e.x(), e.y(),
                  e.z() * 180 / M_PI, planner.footprint_excess({e.x(), e.y(), e.z()}));
    }
    std::printf("taught path: %zu poses, worst footprint excess %.3f\n", contents.path.size(),
                worst);
    if (positional.size() > 3) {
      const int scale = 4;
      cv::Mat img(grid.ny() * scale, grid.nx() * scale, CV_8UC3);
      for (int iy = 0; iy < grid.ny(); ++iy) {
        for (int ix = 0; ix < grid.nx(); ++ix) {
          cv::Vec3b c(255, 255, 255);
          if (grid.occupied(ix, iy)) {
            c = cv::Vec3b(0, 0, 0);
          } else if (grid.blocked(ix, iy)) {
            c = cv::Vec3b(170, 170, 170);
          }
          cv::rectangle(img, cv::Rect(ix * scale, (grid.ny() - 1 - iy) * scale, scale, scale),
                        cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
        }
      }
      auto px = [&](double x, double y) {
        return cv::Point(static_cast<int>((x - grid.origin().x()) / grid.resolution() * scale),
                         static_cast<int>(grid.ny() * scale -
                                          (y - grid.origin().y()) / grid.resolution() * scale));
      };
      for (const auto& n : planner.last_search()) {
        cv::circle(img, px(n.pose.x, n.pose.y), 1, cv::Scalar(255, 160, 0), cv::FILLED);
      }
      for (const auto& p : contents.path) {
        cv::circle(img, px(p.pose.x(), p.pose.y()), 1, cv::Scalar(0, 160, 0), cv::FILLED);
      }
      for (double s = 0.0; s < r.path.length(); s += 0.05) {
        const pl::Pose2 p = r.path.pose_at(s);
        cv::circle(img, px(p.x, p.y), 2, cv::Scalar(0, 0, 255), cv::FILLED);
      }
      cv::circle(img, px(start.x, start.y), 6, cv::Scalar(0, 200, 0), 2);
      cv::circle(img, px(goal.x, goal.y), 6, cv::Scalar(0, 0, 200), 2);
      cv::imwrite(positional[3], img);
    }
    return r.ok() ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
