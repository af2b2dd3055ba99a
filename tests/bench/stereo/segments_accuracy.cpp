// The vertical-segment table of docs/results.md: matched segments at the true vertical edges
// (box edges, door frames, wall ends) of ray-cast rooms, and whether the true edge lies within
// 3 sigma (Mahalanobis distance of the predicted 2x2 covariance, Moon et al. Eq. 4-9).
//   build/dev/tests/bench/stereo/segments_accuracy
#include <cstdio>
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
      "Mahalanobis | non-finite | elsewhere | of which off surface |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n");
  testing::SegmentAccuracy total;
  std::vector<uint32_t> seeds = {1, 2, 3};
  for (uint32_t s = 11; s <= 20; ++s) seeds.push_back(s);
  std::vector<std::pair<bool, uint32_t>> worlds;
  for (uint32_t seed : seeds) worlds.emplace_back(true, seed);
  for (uint32_t seed : {1u, 2u, 11u, 12u, 13u}) worlds.emplace_back(false, seed);
  for (auto [boxes, seed] : worlds) {
    const testing::Scene scene = boxes ? testing::box_room(seed, params.camera_height_m)
                                       : testing::random_room(seed, params.camera_height_m);
    const testing::RenderedPair pair = testing::render(scene, params.camera);
    stereo.process(pair.left, pair.right, pan);
    const testing::SegmentAccuracy a = testing::check_segments(stereo, pan, scene);
    std::printf("| %s %u | %s | %d/%d | %d | %d | %.1f %% | %.2f | %d | %d | %d |\n",
                boxes ? "box room" : "textured room", seed, seed < 10 ? "yes" : "no",
                stereo.stats().left_segments, stereo.stats().right_segments, a.matches, a.at_edges,
                a.at_edges ? 100.0 * a.within_3_sigma / a.at_edges : 0.0, a.worst_mahalanobis,
                a.non_finite, a.elsewhere, a.off_surface);
    total.matches += a.matches;
    total.at_edges += a.at_edges;
    total.within_3_sigma += a.within_3_sigma;
    total.non_finite += a.non_finite;
    total.elsewhere += a.elsewhere;
    total.off_surface += a.off_surface;
    if (a.worst_mahalanobis > total.worst_mahalanobis)
      total.worst_mahalanobis = a.worst_mahalanobis;
  }
  std::printf("| all | | | %d | %d | %.1f %% | %.2f | %d | %d | %d |\n", total.matches,
              total.at_edges, total.at_edges ? 100.0 * total.within_3_sigma / total.at_edges : 0.0,
              total.worst_mahalanobis, total.non_finite, total.elsewhere, total.off_surface);
  return 0;
}
