// scooterctl: the operator's command line for scooterd (DESIGN.md section 12), talking JSON
// lines over the control socket. Exit codes: 0 ok, 1 refused by the daemon, 2 usage, 3 the
// daemon is not reachable.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "app/control_suggest.hpp"
#include "app/scooterctl_client.hpp"
#include "app/scooterctl_teleop.hpp"
#include "scooter_version.hpp"

namespace {

using nlohmann::json;
using scooter::app::ControlClient;
using scooter::app::kCtlOk;
using scooter::app::kCtlRefused;
using scooter::app::kCtlUnreachable;
using scooter::app::kCtlUsage;
using scooter::app::Unreachable;

struct Options {
  std::string socket = "/run/scooterd/control.sock";
  int timeout_ms = 3000;
  bool json = false;
  std::string teach_action;
  std::string map_action;
  std::string map_path;
  std::string record_action;
  std::string record_dir;
  double goto_x = 0.0;
  double goto_y = 0.0;
  std::optional<double> goto_heading_deg;
  double pose_x = 0.0, pose_y = 0.0, pose_heading_deg = 0.0;
  int watch_count = 0;
  std::string raw_request;
  std::string explore_policy;
  std::optional<int> explore_max_images;
  std::optional<int> explore_max_steps;
  scooter::app::TeleopSteps teleop;
};

std::chrono::milliseconds timeout_of(const Options& o) {
  return std::chrono::milliseconds(o.timeout_ms);
}

// An ok:false reply: the daemon's message on stderr, exit 1.
int refused(const json& reply) {
  std::fprintf(stderr, "scooterctl: %s\n",
               reply.value("error", std::string("refused (no reason given)")).c_str());
  return kCtlRefused;
}

int command(ControlClient& client, const Options& o, const json& request, std::string_view name) {
  const json reply = client.request(request, timeout_of(o));
  if (!reply.value("ok", false)) return refused(reply);
  if (o.json) {
    std::printf("%s\n", reply.dump().c_str());
  } else if (reply.contains("dir") && reply["dir"].is_string()) {  // record start|stop
    std::printf("%.*s: ok: %s", static_cast<int>(name.size()), name.data(),
                reply["dir"].get<std::string>().c_str());
    if (reply.contains("can_rx")) {
      std::printf(
          " (%llu CAN frames received, %llu sent, %llu pairs; dropped %llu frames, %llu "
          "pairs)",
          static_cast<unsigned long long>(reply.value("can_rx", uint64_t{0})),
          static_cast<unsigned long long>(reply.value("can_tx", uint64_t{0})),
          static_cast<unsigned long long>(reply.value("pairs", uint64_t{0})),
          static_cast<unsigned long long>(reply.value("can_dropped", uint64_t{0})),
          static_cast<unsigned long long>(reply.value("pairs_dropped", uint64_t{0})));
    }
    std::printf("\n");
  } else if (reply.contains("file") && reply["file"].is_string()) {  // map save|load
    std::printf("%.*s: ok: %s (%llu points, %llu viewpoints)\n", static_cast<int>(name.size()),
                name.data(), reply["file"].get<std::string>().c_str(),
                static_cast<unsigned long long>(reply.value("points", uint64_t{0})),
                static_cast<unsigned long long>(reply.value("viewpoints", uint64_t{0})));
  } else {
    std::printf("%.*s: ok\n", static_cast<int>(name.size()), name.data());
  }
  return kCtlOk;
}

int status(ControlClient& client, const Options& o) {
  const json reply = client.request({{"cmd", "status"}}, timeout_of(o));
  if (!reply.value("ok", false)) return refused(reply);
  const json s = reply.value("status", json::object());
  if (o.json) {
    std::printf("%s\n", s.dump(2).c_str());
  } else {
    std::fputs(scooter::app::format_status(s).c_str(), stdout);
  }
  return kCtlOk;
}

int stats(ControlClient& client, const Options& o) {
  const json reply = client.request({{"cmd", "stats"}}, timeout_of(o));
  if (!reply.value("ok", false)) return refused(reply);
  const json s = reply.value("stats", json::object());
  if (o.json) {
    std::printf("%s\n", s.dump(2).c_str());
  } else {
    std::fputs(scooter::app::format_stats(s).c_str(), stdout);
  }
  return kCtlOk;
}

// A live status line: rewritten in place on a terminal, one line per update otherwise.
int watch(ControlClient& client, const Options& o) {
  const json first = client.request({{"cmd", "watch"}}, timeout_of(o));
  if (!first.value("ok", false)) return refused(first);
  const bool tty = isatty(STDOUT_FILENO) != 0;
  const uint64_t id = first.value("id", uint64_t{0});
  auto print = [&](const json& reply) {
    const json s = reply.value("status", json::object());
    const std::string line = o.json ? s.dump() : s.value("line", std::string("?"));
    if (tty && !o.json) {
      std::printf("\r\x1b[K%s", line.c_str());
    } else {
      std::printf("%s\n", line.c_str());
    }
    std::fflush(stdout);
  };
  print(first);
  // The daemon sends every 0.5 s; three missed updates mean it is gone or stuck.
  const auto silence = std::chrono::milliseconds(std::max(o.timeout_ms, 1500));
  for (int n = 1; o.watch_count == 0 || n < o.watch_count; ++n) {
    std::optional<std::string> line = client.read_line(silence);
    if (!line) throw Unreachable("scooterd stopped sending status updates");
    const json reply = json::parse(*line, nullptr, false);
    if (reply.is_discarded() || reply.value("id", uint64_t{0}) != id) continue;
    print(reply);
  }
  if (tty && !o.json) std::printf("\n");
  return kCtlOk;
}

int send_raw(ControlClient& client, const Options& o) {
  if (o.raw_request.find('\n') != std::string::npos) {
    std::fprintf(stderr, "scooterctl: send: the request must be one line\n");
    return kCtlUsage;
  }
  client.send_line(o.raw_request);
  const std::optional<std::string> line = client.read_line(timeout_of(o));
  if (!line)
    throw Unreachable("no reply from scooterd within " + std::to_string(o.timeout_ms) + " ms");
  std::printf("%s\n", line->c_str());
  const json reply = json::parse(*line, nullptr, false);
  if (reply.is_discarded()) return kCtlRefused;
  if (!reply.value("ok", false)) {
    std::fprintf(stderr, "scooterctl: %s\n", reply.value("error", std::string("refused")).c_str());
    return kCtlRefused;
  }
  return kCtlOk;
}

// The first word that is neither an option nor an option's value: the command.
std::optional<std::string> command_word(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a == "-s" || a == "--socket" || a == "--timeout-ms") {
      ++i;
      continue;
    }
    if (a.starts_with("-")) continue;
    return std::string(a);
  }
  return std::nullopt;
}

// "unknown command 'stauts' (did you mean 'status'?)" for a word that is no subcommand.
bool explain_unknown_command(const CLI::App& app, int argc, char** argv) {
  const std::optional<std::string> word = command_word(argc, argv);
  if (!word) return false;
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    names.push_back(sub->get_name());
  }
  if (std::find(names.begin(), names.end(), *word) != names.end()) return false;
  const std::vector<std::string_view> views(names.begin(), names.end());
  const std::string_view near = scooter::app::suggest(*word, views);
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  std::fprintf(
      stderr, "scooterctl: unknown command '%s'%s; expected one of %s (--help)\n", word->c_str(),
      near.empty() ? "" : (" (did you mean '" + std::string(near) + "'?)").c_str(), list.c_str());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "scooterctl: operate scooterd over its control socket.\n"
      "Exit codes: 0 ok, 1 refused by the daemon, 2 usage, 3 daemon not reachable."};
  app.set_version_flag("--version", std::string("scooterctl ") + scooter::kVersion);
  app.add_option("-s,--socket", o.socket, "The daemon's control socket (control.socket)")
      ->envname("SCOOTER_CONTROL_SOCKET")
      ->capture_default_str();
  app.add_option("--timeout-ms", o.timeout_ms, "How long to wait for a reply")
      ->check(CLI::Range(1, 600000))
      ->capture_default_str();
  app.require_subcommand(1);
  app.fallthrough();  // --socket after the subcommand too

  auto* status_cmd = app.add_subcommand("status", "Mode, health, odometry, CAN state");
  status_cmd->add_flag("--json", o.json, "Print the status as JSON");

  auto* teach = app.add_subcommand("teach", "Start or stop a teach run");
  teach->add_option("action", o.teach_action, "start or stop")
      ->required()
      ->check(CLI::IsMember({"start", "stop"}));

  auto* map = app.add_subcommand("map", "Save or load the map");
  map->add_option("action", o.map_action, "save or load")
      ->required()
      ->check(CLI::IsMember({"save", "load"}));
  map->add_option("path", o.map_path, "Map file")->required();

  auto* record = app.add_subcommand(
      "record",
      "Record the CAN traffic, the frames and the config into DIR (in the state directory, "
      "paths.state_dir), or stop recording");
  record->add_option("action", o.record_action, "start or stop")
      ->required()
      ->check(CLI::IsMember({"start", "stop"}));
  record->add_option("dir", o.record_dir,
                     "start: a new directory, relative to the state directory (e.g. run1)");

  auto* go = app.add_subcommand("goto",
                                "Drive to a goal (world frame, m; heading in deg, "
                                "counter-clockwise from x)");
  go->add_option("x", o.goto_x, "Goal x, m")->required();
  go->add_option("y", o.goto_y, "Goal y, m")->required();
  go->add_option("heading_deg", o.goto_heading_deg, "Heading at the goal, deg");

  auto* repeat = app.add_subcommand("repeat", "Drive the taught route to its end");
  auto* stop = app.add_subcommand("stop", "Stop: back to IDLE from TEACH, REPEAT or EXPLORE");
  auto* reset = app.add_subcommand("reset", "Leave FAULT or ESTOP once the cause has cleared");
  auto* relocalize = app.add_subcommand(
      "relocalize",
      "Find the pose from the loaded map's visual map (IDLE; sweeps the pan head); the result "
      "shows in status");

  auto* explore = app.add_subcommand(
      "explore",
      "Build the visual map on its own (IDLE, armed as for goto): plan, drive, observe and "
      "update until the map holds --max-images images, the next action is unsafe or "
      "--max-steps actions are driven; back to IDLE with the reason in status");
  explore
      ->add_option("--policy", o.explore_policy,
                   "Exploration policy (Sim and Dudek 2003): seedspreader, concentric, "
                   "figureeight, random, triangle or star")
      ->required();
  explore
      ->add_option("--max-images", o.explore_max_images,
                   "Stop when the visual map holds this many images (default: "
                   "explore.max_images)")
      ->check(CLI::Range(1, 100000));
  explore
      ->add_option("--max-steps", o.explore_max_steps,
                   "Stop after this many actions (default: explore.max_steps)")
      ->check(CLI::Range(1, 10000000));
  auto* pose = app.add_subcommand(
      "pose",
      "Give the daemon its pose (IDLE; world frame, m, heading in deg): after an uncertain "
      "relocalization, or instead of one");
  pose->add_option("x", o.pose_x, "x, m")->required();
  pose->add_option("y", o.pose_y, "y, m")->required();
  pose->add_option("heading_deg", o.pose_heading_deg, "Heading, deg")->required();

  auto* stats_cmd = app.add_subcommand("stats",
                                       "Per stage budget, p50, p99, max, overruns; "
                                       "deadline misses; CAN counters");
  stats_cmd->add_flag("--json", o.json, "Print the statistics as JSON");

  auto* watch_cmd = app.add_subcommand("watch", "A live status line (every 0.5 s)");
  watch_cmd->add_flag("--json", o.json, "Print each status as a JSON line");
  watch_cmd->add_option("-n,--count", o.watch_count, "Stop after this many updates (0: never)")
      ->check(CLI::NonNegativeNumber);

  auto* teleop = app.add_subcommand(
      "teleop", "Drive with the arrow keys (IDLE only); each key holds for 300 ms");
  teleop->add_option("--speed-step", o.teleop.speed_step_m_s, "m/s per up/down key")
      ->check(CLI::Range(0.01, 1.0))
      ->capture_default_str();
  teleop->add_option("--steer-step-deg", o.teleop.steering_step_deg, "deg per left/right key")
      ->check(CLI::Range(0.5, 30.0))
      ->capture_default_str();
  teleop->add_option("--max-speed", o.teleop.max_speed_m_s, "Largest speed to ask for, m/s")
      ->check(CLI::Range(0.01, 5.0))
      ->capture_default_str();
  teleop->add_option("--max-steer-deg", o.teleop.max_steering_deg, "Largest steering, deg")
      ->check(CLI::Range(1.0, 89.0))
      ->capture_default_str();

  auto* send = app.add_subcommand("send", "Send one raw JSON request line and print the reply");
  send->add_option("request", o.raw_request, R"(e.g. '{"cmd":"status"}')")->required();

  for (auto* sub : {repeat, stop, reset, teach, map, record, go, explore})
    sub->add_flag("--json", o.json, "Print the reply as JSON");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() != 0 && explain_unknown_command(app, argc, argv)) return kCtlUsage;
    const int code = app.exit(e);  // prints the message or the help
    return code == 0 ? kCtlOk : kCtlUsage;
  }

  try {
    ControlClient client(o.socket);
    if (status_cmd->parsed()) return status(client, o);
    if (stats_cmd->parsed()) return stats(client, o);
    if (watch_cmd->parsed()) return watch(client, o);
    if (send->parsed()) return send_raw(client, o);
    if (teleop->parsed()) {
      if (o.teleop.max_speed_m_s < o.teleop.speed_step_m_s) {
        std::fprintf(stderr, "scooterctl: teleop: --max-speed must be at least --speed-step\n");
        return kCtlUsage;
      }
      return scooter::app::run_teleop(client, o.teleop);
    }
    if (teach->parsed()) {
      return command(client, o, {{"cmd", "teach"}, {"action", o.teach_action}},
                     "teach " + o.teach_action);
    }
    if (map->parsed()) {
      return command(client, o, {{"cmd", "map"}, {"action", o.map_action}, {"path", o.map_path}},
                     "map " + o.map_action);
    }
    if (record->parsed()) {
      if (o.record_action == "start" && o.record_dir.empty()) {
        std::fprintf(stderr, "scooterctl: record start needs DIR, e.g. record start run1\n");
        return kCtlUsage;
      }
      if (o.record_action == "stop" && !o.record_dir.empty()) {
        std::fprintf(stderr, "scooterctl: record stop takes no DIR\n");
        return kCtlUsage;
      }
      json request = {{"cmd", "record"}, {"action", o.record_action}};
      if (o.record_action == "start") request["dir"] = o.record_dir;
      return command(client, o, request, "record " + o.record_action);
    }
    if (go->parsed()) {
      const bool finite = std::isfinite(o.goto_x) && std::isfinite(o.goto_y) &&
                          (!o.goto_heading_deg || std::isfinite(*o.goto_heading_deg));
      if (!finite) {
        std::fprintf(stderr, "scooterctl: goto: X, Y and HEADING_DEG must be finite numbers\n");
        return kCtlUsage;
      }
      json request = {{"cmd", "goto"}, {"x", o.goto_x}, {"y", o.goto_y}};
      if (o.goto_heading_deg) request["heading_deg"] = *o.goto_heading_deg;
      return command(client, o, request, "goto");
    }
    if (repeat->parsed()) return command(client, o, {{"cmd", "repeat"}}, "repeat");
    if (stop->parsed()) return command(client, o, {{"cmd", "stop"}}, "stop");
    if (reset->parsed()) return command(client, o, {{"cmd", "reset"}}, "reset");
    if (relocalize->parsed()) return command(client, o, {{"cmd", "relocalize"}}, "relocalize");
    if (explore->parsed()) {
      json request = {{"cmd", "explore"}, {"policy", o.explore_policy}};
      if (o.explore_max_images) request["max_images"] = *o.explore_max_images;
      if (o.explore_max_steps) request["max_steps"] = *o.explore_max_steps;
      return command(client, o, request, "explore");
    }
    if (pose->parsed()) {
      if (!std::isfinite(o.pose_x) || !std::isfinite(o.pose_y) ||
          !std::isfinite(o.pose_heading_deg)) {
        std::fprintf(stderr, "scooterctl: pose: X, Y and HEADING_DEG must be finite numbers\n");
        return kCtlUsage;
      }
      return command(
          client, o,
          {{"cmd", "pose"}, {"x", o.pose_x}, {"y", o.pose_y}, {"heading_deg", o.pose_heading_deg}},
          "pose");
    }
  } catch (const Unreachable& e) {
    std::fprintf(stderr, "scooterctl: %s\n", e.what());
    return kCtlUnreachable;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooterctl: %s\n", e.what());
    return kCtlUnreachable;
  }
  return kCtlUsage;
}
