// The control socket end to end, in separate processes: scooter-canbus, scooterd with
// config/hil.toml, and scooterctl, with this program as the ECU on the mock bus. Drives the
// daemon with scooterctl (status, unknown command, teach, stop, reset, refusals) and with raw
// malformed and oversized requests; records the bus with `record start|stop` (refusals first,
// then a recording the replay loader accepts); checks the daemon is unaffected, goes to FAULT
// when the ECU falls silent and back to IDLE after a reset; then SIGTERM -> scooterd exits 0.
// Usage: control_hil_test SCOOTERD SCOOTERCTL SCOOTER_CANBUS HIL_TOML
#include <sys/stat.h>

#include <filesystem>

#include "drivers/candump_log.hpp"
#include "drivers/replay/recording.hpp"
#include "tests/hil/hil_support.hpp"

namespace {

using namespace scooter::hil;

struct Run {
  int code = -1;
  std::string out;
  std::string err;
};

class Rig {
 public:
  Rig(std::string scooterctl, std::string dir)
      : ctl_(std::move(scooterctl)), dir_(std::move(dir)) {}

  Run ctl(std::vector<std::string> args) {
    args.insert(args.begin(), {ctl_, "--socket", socket()});
    const std::string out = dir_ + "/ctl.out";
    const std::string err = dir_ + "/ctl.err";
    const pid_t pid = spawn(args, out, err);
    Run run;
    run.code = pid < 0 ? -1 : wait_exit(pid, 30s);
    run.out = slurp(out);
    run.err = slurp(err);
    return run;
  }

  std::string mode() {
    const Run r = ctl({"status", "--json"});
    if (r.code != 0) return "?";
    const json s = json::parse(r.out, nullptr, false);
    return s.is_object() ? s.value("mode", std::string("?")) : "?";
  }

  std::string socket() const { return dir_ + "/control.sock"; }

 private:
  std::string ctl_;
  std::string dir_;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s SCOOTERD SCOOTERCTL SCOOTER_CANBUS HIL_TOML\n", argv[0]);
    return 2;
  }
  const std::string dir = make_temp_dir("control-hil");
  const std::string can_path = dir + "/can.sock";
  Rig rig(argv[2], dir);

  const pid_t broker = spawn({argv[3], can_path}, dir + "/broker.out", dir + "/broker.err");
  check(broker > 0 && eventually([&] { return connectable(can_path, SOCK_SEQPACKET); }, 20s),
        "scooter-canbus listens");
  auto ecu = std::make_unique<FakeEcu>(can_path);
  const pid_t daemon =
      spawn({argv[1], "--config", argv[4], "--set", "can.uri=unix:" + can_path, "--set",
             "control.socket=" + rig.socket(), "--set", "paths.state_dir=" + dir,
             // A late ODOMETRY on a busy machine (other HIL tests rendering) must not latch
             // FAULT at boot; the ECU's silence below still does.
             "--set", "safety.odometry_stale_ms=500"},
            dir + "/scooterd.out", dir + "/scooterd.err");
  check(daemon > 0 && eventually([&] { return connectable(rig.socket(), SOCK_STREAM); }, 30s),
        "scooterd serves its control socket");
  struct stat st {};
  check(stat(rig.socket().c_str(), &st) == 0 && (st.st_mode & 0777) == 0660,
        "the control socket has mode 0660");
  check(eventually([&] { return rig.mode() == "IDLE"; }, 30s),
        "scooterd reaches IDLE with the ECU");

  Run r = rig.ctl({"status"});
  check(r.code == 0 && contains(r.out, "mode       IDLE"),
        "scooterctl status (readable): " + r.out);
  r = rig.ctl({"bogus"});
  check(r.code == 2 && contains(r.err, "unknown command 'bogus'"),
        "an unknown scooterctl command is a usage error (2): " + r.err);
  r = rig.ctl({"send", R"({"id":1,"cmd":"bogus"})"});
  check(r.code == 1 && contains(r.err, "unknown command \"bogus\""),
        "an unknown request is refused by the daemon (1): " + r.err);
  r = rig.ctl({"teach", "start"});
  check(r.code == 0, "teach start: " + r.out + r.err);
  check(eventually([&] { return rig.mode() == "TEACH"; }, 10s), "the daemon is in TEACH");
  r = rig.ctl({"stop"});
  check(r.code == 0 && eventually([&] { return rig.mode() == "IDLE"; }, 10s), "stop -> IDLE");
  r = rig.ctl({"reset"});
  check(r.code == 1 && contains(r.err, "nothing to reset"), "reset in IDLE is refused: " + r.err);
  r = rig.ctl({"repeat"});
  check(r.code == 1 && contains(r.err, "no valid map loaded"), "repeat without a map: " + r.err);
  r = rig.ctl({"goto", "1.5", "-2", "-90"});
  check(r.code == 1 && contains(r.err, "refused by the daemon"), "goto without a map: " + r.err);
  r = rig.ctl({"map", "save", "lab.map"});
  check(r.code == 1 && contains(r.err, "'map save' refused by the daemon: no map to save"),
        "map save without a map (no camera frames): " + r.err);
  r = rig.ctl({"map", "save", "../lab.map"});
  check(r.code == 1 && contains(r.err, "is outside the state directory"),
        "map save outside the state directory: " + r.err);
  r = rig.ctl({"map", "load", "missing.map"});
  check(r.code == 1 && contains(r.err, dir + "/missing.map") && contains(r.err, "No such file"),
        "map load of a missing file names it: " + r.err);
  r = rig.ctl({"stats"});
  check(r.code == 0 && contains(r.out, "sense") && contains(r.out, "deadline misses"),
        "scooterctl stats: " + r.out);
  r = rig.ctl({"watch", "--count", "2"});
  check(r.code == 0 && contains(r.out, "IDLE"), "scooterctl watch: " + r.out);

  {
    Raw raw(rig.socket());
    raw.send_all("{oops\n");
    auto reply = raw.line();
    check(reply && (*reply)["ok"] == false &&
              contains((*reply)["error"].get<std::string>(), "malformed JSON"),
          "malformed JSON -> an error reply");
    raw.send_all(R"({"id":2,"cmd":"status","extra":1})"
                 "\n");
    reply = raw.line();
    check(reply && (*reply)["id"] == 2 &&
              contains((*reply)["error"].get<std::string>(), "takes no arguments"),
          "an unknown argument -> an error reply on the same connection");
    raw.send_all(R"({"id":3,"cmd":"status"})"
                 "\n");
    reply = raw.line();
    check(reply && (*reply)["ok"] == true && (*reply)["status"]["mode"] == "IDLE",
          "the connection is kept after errors");
  }
  {
    Raw raw(rig.socket());
    std::thread writer([&] { raw.send_all(std::string(100 * 1024, 'x')); });
    const auto reply = raw.line();
    writer.join();
    check(reply && (*reply)["error_kind"] == "too_long", "a 100 KiB line -> an error reply");
    check(!raw.line() && raw.eof(), "... and the connection is closed cleanly (end of file)");
  }
  check(rig.mode() == "IDLE", "the daemon is unaffected by the bad requests");

  r = rig.ctl({"send", R"({"cmd":"teleop","speed":0.2,"steering_deg":5})"});
  check(r.code == 0, "teleop in IDLE is accepted: " + r.out + r.err);
  check(eventually([&] { return ecu->enabled_drive_commands() > 0; }, 5s),
        "the ECU receives enabled drive commands");
  check(eventually([&] { return !ecu->last_drive_enabled(); }, 5s),
        "... until the dead man expires (no request for 300 ms)");
  r = rig.ctl({"send", R"({"cmd":"teleop","speed":9})"});
  check(r.code == 1 && contains(r.err, "robot.max_speed_m_s"), "teleop too fast: " + r.err);

  // record start DIR / record stop on the running daemon (issue 8 item 6).
  r = rig.ctl({"record", "stop"});
  check(r.code == 1 && contains(r.err, "'record stop': not recording"),
        "record stop without a recording is refused: " + r.err);
  r = rig.ctl({"record", "start"});
  check(r.code == 2 && contains(r.err, "record start needs DIR"),
        "record start without DIR is a usage error: " + r.err);
  r = rig.ctl({"send", R"({"cmd":"record","action":"start"})"});
  check(r.code == 1 && contains(r.err, "'record start' needs 'dir'"),
        "a record start request without dir is invalid: " + r.err);
  r = rig.ctl({"record", "start", "../elsewhere"});
  check(r.code == 1 && contains(r.err, "is outside the state directory"),
        "record start outside the state directory: " + r.err);
  std::filesystem::create_directories(dir + "/used");
  std::ofstream(dir + "/used/x") << "x";
  r = rig.ctl({"record", "start", "used"});
  check(r.code == 1 && contains(r.err, "exists and is not empty"),
        "record start into a directory in use: " + r.err);
  r = rig.ctl({"status"});
  check(r.code == 0 && contains(r.out, "recording  no"), "status: not recording: " + r.out);
  const std::string run = dir + "/run1";
  r = rig.ctl({"record", "start", "run1"});
  check(r.code == 0 && contains(r.out, "record start: ok: " + run),
        "record start run1: " + r.out + r.err);
  r = rig.ctl({"record", "start", "run2"});
  check(r.code == 1 && contains(r.err, "already recording to " + run),
        "a second record start is refused: " + r.err);
  check(!std::filesystem::exists(dir + "/run2"), "... and creates nothing");
  r = rig.ctl({"send", R"({"cmd":"teleop","speed":0.1})"});
  check(r.code == 0, "teleop while recording: " + r.err);
  std::this_thread::sleep_for(1s);
  r = rig.ctl({"status"});
  check(r.code == 0 && contains(r.out, "recording  " + run), "status says where: " + r.out);
  r = rig.ctl({"status", "--json"});
  {
    const json s = json::parse(r.out, nullptr, false);
    check(s.is_object() && s["recording"].is_object() && s["recording"]["dir"] == run &&
              s["recording"].value("can_frames", 0) > 0,
          "status --json: recording with CAN frames: " + r.out);
  }
  r = rig.ctl({"record", "stop", "--json"});
  const json stopped = json::parse(r.out, nullptr, false);
  check(r.code == 0 && stopped.is_object() && stopped["dir"] == run &&
            stopped.value("can_rx", 0) > 0 && stopped.value("can_tx", 0) > 0,
        "record stop: " + r.out + r.err);
  check(rig.mode() == "IDLE" && rig.ctl({"status"}).out.find("recording  no") != std::string::npos,
        "the daemon is IDLE and no longer records");
  try {
    const scooter::drivers::replay::Recording rec(run);
    const std::vector<uint8_t> log = rec.read_checked("can.log");
    uint64_t rx = 0, tx = 0;
    std::string text(log.begin(), log.end());
    std::size_t begin = 0;
    bool parsed = true;
    while (begin < text.size()) {
      const std::size_t end = text.find('\n', begin);
      scooter::drivers::CandumpRecord record;
      std::string error;
      parsed = parsed && scooter::drivers::parse_candump_line(
                             std::string_view(text).substr(begin, end - begin), record, &error);
      (record.direction == scooter::drivers::CanDirection::kRx ? rx : tx) += 1;
      begin = end == std::string::npos ? text.size() : end + 1;
    }
    check(parsed && rx == rec.can_rx() && tx == rec.can_tx() &&
              rx == stopped.value("can_rx", uint64_t{0}) &&
              tx == stopped.value("can_tx", uint64_t{0}) && rec.lists("config.toml"),
          "the recording is complete and readable: manifest and CRCs check, " + std::to_string(rx) +
              " received and " + std::to_string(tx) + " sent candump lines as the reply counted");
  } catch (const std::exception& e) {
    check(false, std::string("the recording is readable: ") + e.what());
  }

  auto black_boxes = [&] {
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      const std::string name = e.path().filename().string();
      if (name.starts_with("blackbox-") && name.ends_with("-fault.jsonl")) {
        files.push_back(e.path().string());
      }
    }
    return files;
  };
  const size_t boxes_before = black_boxes().size();
  ecu->set_on(false);
  check(eventually([&] { return rig.mode() == "FAULT"; }, 10s), "ECU silent -> FAULT");
  check(eventually([&] { return black_boxes().size() == boxes_before + 1; }, 10s),
        "the FAULT entry writes a black box to the state directory");
  {
    std::vector<std::string> files = black_boxes();
    std::sort(files.begin(), files.end());
    const std::string text = files.empty() ? std::string() : slurp(files.back());
    const auto header = nlohmann::json::parse(text.substr(0, text.find('\n')), nullptr, false);
    check(header.is_object() && header["mode"] == "FAULT" && header["cause"] == "odometry stale" &&
              header.value("records", 0) > 0 && header.value("records", 0) <= 200 &&
              std::count(text.begin(), text.end(), '\n') == header.value("records", 0) + 1,
          "... with the cycles before it (at most 10 s: 200), caused by odometry stale: " +
              (header.is_object() ? header.dump() : std::string("no header")));
  }
  r = rig.ctl({"reset"});
  check(r.code == 1 && contains(r.err, "odometry stale"), "reset while still stale: " + r.err);
  ecu->set_on(true);
  check(eventually([&] { return rig.ctl({"reset"}).code == 0; }, 10s),
        "ECU back -> reset accepted");
  check(eventually([&] { return rig.mode() == "IDLE"; }, 10s), "... and IDLE again");

  {
    const std::string missing = dir + "/nobody.sock";
    const pid_t pid =
        spawn({argv[2], "--socket", missing, "status"}, dir + "/u.out", dir + "/u.err");
    const int code = wait_exit(pid, 20s);
    check(code == 3, "no daemon at the socket -> exit 3: " + slurp(dir + "/u.err"));
  }

  kill(daemon, SIGTERM);
  const int daemon_exit = wait_exit(daemon, 20s);
  check(daemon_exit == 0, "SIGTERM -> scooterd exits 0 (got " + std::to_string(daemon_exit) + ")");
  check(!std::filesystem::exists(rig.socket()), "scooterd removed its control socket");
  check(ecu->drive_commands() > 0, "the ECU received drive commands");
  ecu.reset();
  kill(broker, SIGTERM);
  wait_exit(broker, 20s);

  if (failures() != 0) {
    std::printf("--- scooterd stderr ---\n%s\n", slurp(dir + "/scooterd.err").c_str());
  }
  std::filesystem::remove_all(dir);
  std::printf("%s\n", failures() == 0 ? "PASS" : "FAIL");
  return failures() == 0 ? 0 : 1;
}
