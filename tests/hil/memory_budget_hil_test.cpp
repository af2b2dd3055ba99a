// Issue 8 item 8: scooterd's peak RSS, as `scooterctl stats` reports it, at 640x480 with a
// 100k-point map (the budget is 100 MB; see kBudgetMb). Separate processes: scooter-canbus,
// scooter-sim --serve (partition world, 640x480 shm camera) and scooterd. A teach run (the
// simulated person drives) gives a map, saved over the control socket; this program densifies it to
// 100 000 points (each point with jittered copies, seen from its first viewpoint); a fresh
// scooterd, started where the first one started, loads it and repeats on it: stereo, localization
// against all 100 000 points, gaze, planning and following. Then `stats` gives the peak RSS. Usage:
// memory_budget_hil_test SCOOTER_CANBUS SCOOTER_SIM SCOOTERD SOURCE_DIR
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "estimation/map_file.hpp"
#include "rt/atomic_file.hpp"
#include "tests/hil/hil_support.hpp"

namespace {

using namespace scooter::hil;
namespace estimation = scooter::estimation;

// Issue 8's budget (docs/performance.md, "Memory of the whole daemon").
constexpr double kBudgetMb = 100.0;
constexpr std::size_t kPoints = 100'000;

estimation::MapContents densify(const estimation::MapContents& taught, std::size_t target) {
  estimation::MapContents dense = taught;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> jitter(0.0, 0.01);
  const std::size_t n = taught.points.size();
  std::vector<std::vector<uint32_t>> copies(n);
  for (std::size_t i = 0; dense.points.size() < target; i = (i + 1) % n) {
    estimation::MapPoint p = taught.points[i];
    p.position += Eigen::Vector2d(jitter(rng), jitter(rng));
    copies[i].push_back(static_cast<uint32_t>(dense.points.size()));
    dense.points.push_back(p);
  }
  // A copy is seen from the first viewpoint that saw its original (a long route would have
  // about as many ids per point: map.capacity bounds the points, the history its ids).
  std::vector<bool> done(n, false);
  for (estimation::StoredViewpoint& v : dense.viewpoints) {
    const std::vector<uint32_t> seen = v.seen;
    for (uint32_t i : seen) {
      if (i >= n || done[i]) continue;
      done[i] = true;
      v.seen.insert(v.seen.end(), copies[i].begin(), copies[i].end());
    }
  }
  return dense;
}

struct Rig {
  std::string canbus, sim, scooterd, src, dir, can, shm, control, state;

  pid_t start_sim(bool person_drives, const std::string& log) const {
    std::vector<std::string> args = {
        sim,      "--serve",     "--world",  src + "/sim/worlds/partition.toml",
        "--can",  "unix:" + can, "--camera", "shm:" + shm,
        "--quiet"};
    if (person_drives) {
      args.push_back("--scenario");
      args.push_back("teach");
    }
    return spawn(args, dir + "/" + log + ".out", dir + "/" + log + ".err");
  }
  // stale_ms: the odometry and head-state checks. The memory is tested here, not the 50 ms
  // odometry check, which a rendering simulator on a busy 2-core machine can trip; for the
  // teach run also the simulator's start (seconds on a loaded machine), which would latch
  // FAULT before the person drives.
  pid_t start_daemon(const std::string& log, int stale_ms) const {
    const std::string stale = std::to_string(stale_ms);
    return spawn({scooterd, "--config", src + "/config/hil.toml", "--set", "can.uri=unix:" + can,
                  "--set", "camera.uri=shm:" + shm, "--set", "control.socket=" + control, "--set",
                  "paths.state_dir=" + state, "--set", "camera.width_px=640", "--set",
                  "camera.height_px=480", "--set", "map.capacity=100000",
                  // The vehicle's memory lock (config/hil.toml leaves it off): every page the
                  // daemon touches is locked (MCL_ONFAULT). Without CAP_IPC_LOCK it degrades
                  // with a warning and the figure is the unlocked one; the test says which.
                  "--set", "rt.mlockall=true", "--set", "safety.odometry_stale_ms=" + stale,
                  "--set", "safety.head_stale_ms=" + stale},
                 dir + "/" + log + ".out", dir + "/" + log + ".err");
  }
};

std::string mode_of(Control& c) {
  const auto s = c.status();
  return s ? s->value("mode", std::string("?")) : "?";
}

// IDLE, resetting an odometry-stale FAULT that a late frame at start-up can latch.
bool reach_idle(Control& c) {
  return eventually(
      [&] {
        const std::string mode = mode_of(c);
        if (mode == "FAULT") c.call("reset");
        return mode == "IDLE";
      },
      30s, 200ms);
}

void stop(pid_t pid) {
  if (pid <= 0) return;
  kill(pid, SIGTERM);
  wait_exit(pid, 15s);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s SCOOTER_CANBUS SCOOTER_SIM SCOOTERD SOURCE_DIR\n", argv[0]);
    return 2;
  }
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // A sanitizer's shadow memory and quarantine make the RSS of its build meaningless.
  std::printf("skipped: a sanitizer build measures its shadow memory, not scooterd's\n");
  return 77;
#endif
  const std::string dir = make_temp_dir("memory-hil");
  Rig rig{argv[1],
          argv[2],
          argv[3],
          argv[4],
          dir,
          dir + "/can.sock",
          "memory-hil-" + std::to_string(getpid()),
          dir + "/control.sock",
          dir + "/state"};
  std::filesystem::create_directories(rig.state);
  Control control(rig.control);

  const pid_t broker = spawn({rig.canbus, rig.can}, dir + "/broker.out", dir + "/broker.err");
  check(broker > 0 && eventually([&] { return connectable(rig.can, SOCK_SEQPACKET); }, 20s),
        "scooter-canbus listens");

  // 1. Teach: scooterd first, so it sees the person's manual bit rise.
  pid_t daemon = rig.start_daemon("teach-scooterd", 10000);
  check(daemon > 0 && eventually([&] { return connectable(rig.control, SOCK_STREAM); }, 30s),
        "scooterd serves its control socket");
  pid_t sim = rig.start_sim(true, "teach-sim");
  check(eventually([&] { return mode_of(control) == "TEACH"; }, 30s), "the person drives: TEACH");
  check(eventually(
            [&] {
              const auto s = control.status();
              return s && (*s)["mode"] == "IDLE" && s->value("map_points", uint64_t{0}) > 100;
            },
            90s, 200ms),
        "the teach run ends in IDLE with a map");
  Raw raw(rig.control);
  const auto saved =
      raw.request({{"id", 1}, {"cmd", "map"}, {"action", "save"}, {"path", "taught.map"}});
  check(saved && saved->value("ok", false), "map save taught.map");
  stop(daemon);
  stop(sim);

  // 2. The taught map, densified to 100 000 points.
  bool dense_ok = false;
  try {
    const std::string taught_file = rig.state + "/taught.map";
    const estimation::MapContents taught =
        estimation::decode_map(scooter::rt::read_file(taught_file), taught_file);
    const estimation::MapContents dense = densify(taught, kPoints);
    scooter::rt::write_file_atomically(rig.state + "/dense.map", estimation::encode_map(dense));
    std::printf("taught map: %zu points, %zu viewpoints; dense map: %zu points\n",
                taught.points.size(), taught.viewpoints.size(), dense.points.size());
    dense_ok = dense.points.size() == kPoints;
  } catch (const std::exception& e) {
    std::printf("densify: %s\n", e.what());
  }
  check(dense_ok, "a 100 000-point map from the taught one");

  // 3. Repeat on it: the simulated scooter back at the start, obeying DRIVE_COMMAND.
  sim = rig.start_sim(false, "repeat-sim");
  daemon = rig.start_daemon("repeat-scooterd", 500);
  check(daemon > 0 && eventually([&] { return connectable(rig.control, SOCK_STREAM); }, 30s),
        "a fresh scooterd serves its control socket");
  check(reach_idle(control), "the fresh scooterd reaches IDLE");
  Raw raw2(rig.control);
  const auto loaded =
      raw2.request({{"id", 2}, {"cmd", "map"}, {"action", "load"}, {"path", "dense.map"}}, 60s);
  check(loaded && loaded->value("ok", false) && (*loaded)["points"] == kPoints,
        "map load dense.map: " + (loaded ? loaded->dump() : std::string("no reply")));
  check(eventually(
            [&] { return control.status().value_or(json::object()).value("repeat_ready", false); },
            20s),
        "the loop takes the 100k-point map for repeat");
  const auto repeat = raw2.request({{"id", 3}, {"cmd", "repeat"}});
  check(repeat && repeat->value("ok", false),
        "repeat accepted: " + (repeat ? repeat->dump() : std::string("no reply")));
  bool repeating = false;
  std::string last_mode;
  eventually(
      [&] {
        last_mode = mode_of(control);
        repeating = repeating || last_mode == "REPEAT";
        return repeating && last_mode != "REPEAT";  // arrived (IDLE) or stopped (FAULT)
      },
      60s, 200ms);
  check(repeating, "scooterd drove in REPEAT on the 100k-point map (then " + last_mode + ")");
  const auto stats = control.stats();
  const auto status = control.status();
  check(stats.has_value() && status.has_value(), "stats and status");
  if (stats && status) {
    const double rss = (*stats)["process"].value("peak_rss_mb", 1e9);
    const auto& locked = (*stats)["process"]["locked_mb"];
    const double locked_mb = locked.is_number() ? locked.get<double>() : 0.0;
    std::printf("scooterd: %s\n", locked_mb > 0.0 ? ("memory locked (rt.mlockall, MCL_ONFAULT): " +
                                                     std::to_string(locked_mb) + " MB")
                                                        .c_str()
                                                  : "memory not locked (mlockall not permitted)");
    std::printf("scooterd: peak RSS %.1f MB with %llu map points, %llu stereo pairs; mode %s\n",
                rss, static_cast<unsigned long long>(status->value("map_points", uint64_t{0})),
                static_cast<unsigned long long>(status->value("stereo_pairs", uint64_t{0})),
                status->value("mode", std::string("?")).c_str());
    check(status->value("stereo_pairs", uint64_t{0}) > 20, "stereo ran on the shm camera");
    check(rss <= kBudgetMb, "peak RSS " + std::to_string(rss) + " MB within issue 8's budget of " +
                                std::to_string(static_cast<int>(kBudgetMb)) + " MB");
  }
  stop(daemon);
  stop(sim);
  kill(broker, SIGTERM);
  wait_exit(broker, 10s);
  if (failures() != 0) {
    for (const char* log : {"teach-scooterd", "repeat-scooterd", "repeat-sim"}) {
      std::printf("--- %s stderr ---\n%s\n", log, slurp(dir + "/" + log + ".err").c_str());
    }
  }
  std::filesystem::remove_all(dir);
  std::printf("%s\n", failures() == 0 ? "PASS" : "FAIL");
  return failures() == 0 ? 0 : 1;
}
