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
// A second table splits the ROI step into its pieces (LandmarkPiece: segments, each tried
// plane's line fit, its boundary edges, extraction, fusion; and the dense disparity inside
// them), and a third runs a fourth tracker with a deadline, as the daemon does: each call
// (one cycle) gets `budget` ms of thread CPU time (LANDMARK_BUDGET_MS, default 4: the 5 ms
// localize budget less the range-profile fix's p99 of about 1 ms, bench_map), and a pair left
// unfinished is resumed in the next call; it prints each call's time, the calls per pair, and
// whether its store ends as the unbounded tracker's (its fusion differs by design: a pair
// finished late fuses nothing).
//   build/dev/tests/bench/landmarks/landmark_step_bench [repetitions] [world ...]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <limits>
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

int64_t thread_cpu_ns(const void*) {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;
  std::vector<std::string> worlds;
  for (int i = 2; i < argc; ++i) worlds.emplace_back(argv[i]);
  if (worlds.empty()) worlds = {"partition", "lab"};
  const char* budget_env = std::getenv("LANDMARK_BUDGET_MS");
  const double budget_ms = budget_env != nullptr ? std::atof(budget_env) : 4.0;
  const auto budget_ns = static_cast<int64_t>(budget_ms * 1e6);
  cv::setNumThreads(1);
  struct PieceRow {
    std::string world;
    std::vector<double> ms[estimation::kLandmarkPieces];
    std::vector<double> dense_ms;
  };
  struct DeadlineRow {
    std::string world;
    std::vector<double> bm_ms, call_ms, calls_per_pair;
    uint64_t overruns = 0, deferred = 0, stale = 0, calls = 0;
    bool same_store = true;
  };
  std::vector<PieceRow> piece_rows;
  std::vector<DeadlineRow> deadline_rows;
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
    estimation::LandmarkTracker anytime(stereo, options.segments, roi_params);
    PieceRow& pieces = piece_rows.emplace_back();
    pieces.world = name;
    DeadlineRow& dl = deadline_rows.emplace_back();
    dl.world = name;
    // Timed by the tracker, never stopping.
    const estimation::SearchDeadline unbounded{std::numeric_limits<int64_t>::max(), &thread_cpu_ns,
                                               nullptr};
    const cv::Ptr<cv::StereoBM> bm = cv::StereoBM::create(64, 15);
    cv::Mat left, right, peer;
    std::vector<double> bm_ms, full_ms, roi_ms, seg_ms, roi_px;
    estimation::VerticalSegmentStereo segments(stereo, options.segments);
    bool same = true;
    uint64_t pairs = 0;
    for (int rep = 0; rep < reps; ++rep) {
      full.reset();
      roi.reset();
      anytime.reset();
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
          roi.update(left, right, pan, t_ns, planes, b, true, -1, unbounded);
          const int used_roi = roi.last_used();
          roi_ms.push_back(bench::thread_cpu_ms() - t0);
          for (int k = 0; k < estimation::kLandmarkPieces; ++k) {
            const auto piece = static_cast<estimation::LandmarkPiece>(k);
            pieces.ms[k].push_back(1e-6 * static_cast<double>(roi.last_piece_ns(piece)));
          }
          pieces.dense_ms.push_back(1e-6 * static_cast<double>(roi.last_dense_ns()));
          // The anytime tracker: one call per cycle, each with the stage's budget.
          {
            estimation::RobotState c;  // the state b started from
            c.mean << pose.x, pose.y, pose.theta, pan;
            c.covariance = Eigen::Vector4d(9e-4, 9e-4, 3e-4, 1e-5).asDiagonal();
            int calls = 0;
            estimation::LandmarkProgress p = estimation::LandmarkProgress::kIdle;
            do {
              const double c0 = bench::thread_cpu_ms();
              const estimation::SearchDeadline deadline{thread_cpu_ns(nullptr) + budget_ns,
                                                        &thread_cpu_ns, nullptr};
              p = calls == 0 ? anytime.update(left, right, pan, t_ns, planes, c, true, -1, deadline)
                             : anytime.resume(planes, c, deadline);
              const double took = bench::thread_cpu_ms() - c0;
              dl.call_ms.push_back(took);
              if (took > budget_ms) ++dl.overruns;
              ++calls;
            } while (p == estimation::LandmarkProgress::kDeferred && calls < 100);
            dl.calls_per_pair.push_back(calls);
            if (std::getenv("LANDMARK_DEBUG") != nullptr &&
                (anytime.last_plane() != roi.last_plane() ||
                 anytime.last_extracted() != roi.last_extracted() ||
                 anytime.store().size() != roi.store().size()))
              std::printf("pair %llu: calls %d plane %d/%d extracted %d/%d store %d/%d\n",
                          static_cast<unsigned long long>(pairs), calls, anytime.last_plane(),
                          roi.last_plane(), anytime.last_extracted(), roi.last_extracted(),
                          anytime.store().size(), roi.store().size());
            dl.calls += static_cast<uint64_t>(calls);
            dl.bm_ms.push_back(bm_ms.back());
          }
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
      const auto& as = anytime.stats();
      bool same_slots = anytime.store().size() == roi.store().size();
      for (size_t i = 0; same_slots && i < roi.store().slots().size(); ++i) {
        const estimation::Landmark& x = anytime.store().slots()[i];
        const estimation::Landmark& y = roi.store().slots()[i];
        same_slots = x.id == y.id && x.world == y.world &&
                     x.world_covariance == y.world_covariance && x.observations == y.observations;
      }
      dl.same_store = dl.same_store && as.extracted == rs.extracted && same_slots;
      dl.deferred += as.deferred;
      dl.stale += as.stale;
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
  std::printf("\nthe ROI step in pieces, p50 / p99 per pair (ms; 0 where a pair has none)\n");
  std::printf("%-10s", "world");
  for (int k = 0; k < estimation::kLandmarkPieces; ++k)
    std::printf(" | %-15s", estimation::to_string(static_cast<estimation::LandmarkPiece>(k)));
  std::printf(" | %-15s\n", "dense (in them)");
  for (const PieceRow& row : piece_rows) {
    std::printf("%-10s", row.world.c_str());
    for (int k = 0; k < estimation::kLandmarkPieces; ++k)
      std::printf(" | %6.2f / %6.2f", bench::percentile(row.ms[k], 0.5),
                  bench::percentile(row.ms[k], 0.99));
    std::printf(" | %6.2f / %6.2f\n", bench::percentile(row.dense_ms, 0.5),
                bench::percentile(row.dense_ms, 0.99));
  }
  std::printf(
      "\nwith a deadline of %.2f ms per call (one call a cycle, a pair resumed until done)\n",
      budget_ms);
  std::printf("%-10s | %-16s | %-20s | %7s | %8s | %-13s | %8s %6s | %s\n", "world",
              "StereoBM p50/p99", "call p50/p99/max", "p99/BM", "overruns", "calls/pair 50/99",
              "deferred", "stale", "same store");
  bool all_same_store = true;
  for (const DeadlineRow& row : deadline_rows) {
    all_same_store = all_same_store && row.same_store;
    std::printf(
        "%-10s | %6.2f / %6.2f | %5.2f / %5.2f / %5.2f | %7.3f | %3llu/%-4llu | %5.0f / %5.0f | "
        "%8llu %6llu | %s\n",
        row.world.c_str(), bench::percentile(row.bm_ms, 0.5), bench::percentile(row.bm_ms, 0.99),
        bench::percentile(row.call_ms, 0.5), bench::percentile(row.call_ms, 0.99),
        bench::percentile(row.call_ms, 1.0),
        bench::percentile(row.call_ms, 0.99) / bench::percentile(row.bm_ms, 0.5),
        static_cast<unsigned long long>(row.overruns), static_cast<unsigned long long>(row.calls),
        bench::percentile(row.calls_per_pair, 0.5), bench::percentile(row.calls_per_pair, 0.99),
        static_cast<unsigned long long>(row.deferred), static_cast<unsigned long long>(row.stale),
        row.same_store ? "yes" : "NO");
  }
  std::printf(
      "(overruns: calls over the budget, of all calls; p99/BM: a call's p99 over StereoBM's "
      "p50)\n");
  return all_same && all_same_store ? 0 : 1;
}
