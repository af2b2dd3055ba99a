// The vertical-segment table of docs/results.md: matched segments at the true vertical edges
// (box edges, door frames, wall ends) of ray-cast rooms, and whether the true edge lies within
// 3 sigma (Mahalanobis distance of the predicted 2x2 covariance, Moon et al. Eq. 4-9).
//   build/dev/tests/bench/stereo/segments_accuracy
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "estimation/vertical_segments.hpp"
#include "tests/unit/estimation/segment_truth.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

int main() {
  using namespace scooter::estimation;
  StereoParams params;  // 640x480, f 500 px, baseline 0.12 m, disparities 1-64
  params.head_offset_m = Eigen::Vector2d(0.25, -0.05);
  const VerticalSegmentParams segment_params;
  VerticalSegmentStereo stereo(params, segment_params);
  const double pan = 0.3;
  std::printf(
      "| world | tuned on | segments L/R | matches | at true edges | within 3 sigma | worst "
      "Mahalanobis | elsewhere | of which off surface |\n"
      "|---|---|---|---|---|---|---|---|---|\n");
  auto row = [](const char* world, const char* tuned, const char* segments,
                const testing::SegmentAccuracy& a) {
    char within[32] = "-", worst[32] = "-";
    if (a.at_edges > 0) {
      std::snprintf(within, sizeof within, "%.1f %%", 100.0 * a.within_3_sigma / a.at_edges);
      std::snprintf(worst, sizeof worst, "%.2f", a.worst_mahalanobis);
    }
    std::printf("| %s | %s | %s | %d | %d | %s | %s | %d | %d |\n", world, tuned, segments,
                a.matches, a.at_edges, within, worst, a.elsewhere, a.off_surface);
  };
  testing::SegmentAccuracy total, boxes_total;
  std::vector<uint32_t> seeds = {1, 2, 3};
  for (uint32_t s = 11; s <= 20; ++s) seeds.push_back(s);
  std::vector<std::pair<bool, uint32_t>> worlds;
  for (uint32_t seed : seeds) worlds.emplace_back(true, seed);
  for (uint32_t seed : {1u, 2u, 11u, 12u, 13u}) worlds.emplace_back(false, seed);
  auto add = [](testing::SegmentAccuracy& sum, const testing::SegmentAccuracy& a) {
    sum.matches += a.matches;
    sum.at_edges += a.at_edges;
    sum.within_3_sigma += a.within_3_sigma;
    sum.non_finite += a.non_finite;
    sum.elsewhere += a.elsewhere;
    sum.off_surface += a.off_surface;
    sum.worst_mahalanobis = std::max(sum.worst_mahalanobis, a.worst_mahalanobis);
  };
  for (auto [boxes, seed] : worlds) {
    const testing::Scene scene = boxes ? testing::box_room(seed, params.camera_height_m)
                                       : testing::random_room(seed, params.camera_height_m);
    const testing::RenderedPair pair = testing::render(scene, params.camera);
    stereo.process(pair.left, pair.right, pan);
    const testing::SegmentAccuracy a = testing::check_segments(stereo, pan, scene);
    const std::string world =
        std::string(boxes ? "box room " : "textured room ") + std::to_string(seed);
    const std::string segments = std::to_string(stereo.stats().left_segments) + "/" +
                                 std::to_string(stereo.stats().right_segments);
    row(world.c_str(), seed < 10 ? "yes" : "no", segments.c_str(), a);
    add(total, a);
    if (boxes) add(boxes_total, a);
  }
  row("all", "", "", total);
  std::printf(
      "\nbox rooms: %d of %d matches at true edges within 3 sigma (%.1f %%); "
      "non-finite positions or covariances: %d\n",
      boxes_total.within_3_sigma, boxes_total.at_edges,
      boxes_total.at_edges ? 100.0 * boxes_total.within_3_sigma / boxes_total.at_edges : 0.0,
      total.non_finite);
  return 0;
}
