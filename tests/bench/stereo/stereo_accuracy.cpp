// The accuracy table of docs/results.md: the stereo stage with default parameters on
// 640x480 ray-cast rooms (seeds 1-2 were looked at while tuning, 11-20 never were), each
// against its exact ground truth. Not a test: prints the table.
//   build/dev/tests/bench/stereo/stereo_accuracy
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "estimation/stereo_pipeline.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

using namespace scooter::estimation;

int main() {
  StereoParams p;  // defaults: 640x480, f 500 px, baseline 0.12 m
  p.head_offset_m = Eigen::Vector2d(0.25, -0.05);
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  std::printf(
      "| world | tuned on | matches | off > 1 px | of them voting | voting off > 1 px | "
      "object points 1-6 m | within 3 sigma | > 20 cm from surface | non-finite |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  long total_matches = 0, total_gross = 0, total_voting = 0, total_voting_gross = 0;
  long total_points = 0, total_in = 0, total_far = 0;
  for (uint32_t seed : {1u, 2u, 11u, 12u, 13u, 14u, 15u, 16u, 17u, 18u, 19u, 20u}) {
    const testing::Scene scene = testing::random_room(seed, p.camera_height_m);
    const testing::RenderedPair pair = testing::render(scene, p.camera);
    pipeline.process(pair.left, pair.right, 0.3, 0, obs);
    // "voting": the matches the object-point stage uses (match_use), every one of them
    // left-right checked; the others (floor, ceiling, beyond range) skip the check.
    int compared = 0, gross = 0, voting = 0, voting_gross = 0;
    for (const StereoMatch& m : pipeline.matcher().matches()) {
      const double z = pair.depth_right.at<double>(m.y, m.x_right);
      if (z <= 0.0) continue;
      const bool off =
          std::abs(double{m.disparity_px} - p.camera.focal_px * p.camera.baseline_m / z) > 1.0;
      ++compared;
      gross += off;
      if (match_use(p, m.x_right, m.y, m.disparity_px) == MatchUse::kVote) {
        ++voting;
        voting_gross += off;
      }
    }
    const testing::Accuracy a = testing::check_points(obs, p, scene);
    std::printf("| room %u | %s | %d | %.2f %% | %d | %.2f %% | %d | %.1f %% | %.1f %% | %d |\n",
                seed, seed < 10 ? "yes" : "no", compared, 100.0 * gross / compared, voting,
                100.0 * voting_gross / std::max(1, voting), a.points,
                100.0 * a.within_3_sigma / a.points, 100.0 * a.beyond_20cm / a.points,
                a.non_finite);
    total_matches += compared;
    total_gross += gross;
    total_voting += voting;
    total_voting_gross += voting_gross;
    total_points += a.points;
    total_in += a.within_3_sigma;
    total_far += a.beyond_20cm;
  }
  std::printf(
      "| all | | %ld | %.2f %% | %ld | %.2f %% | %ld | %.1f %% | %.1f %% | |\n", total_matches,
      100.0 * static_cast<double>(total_gross) / static_cast<double>(total_matches), total_voting,
      100.0 * static_cast<double>(total_voting_gross) / static_cast<double>(total_voting),
      total_points, 100.0 * static_cast<double>(total_in) / static_cast<double>(total_points),
      100.0 * static_cast<double>(total_far) / static_cast<double>(total_points));
  return 0;
}
