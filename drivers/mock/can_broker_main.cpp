// scooter-canbus PATH: the mock CAN bus broker as a program, for hardware-in-the-loop runs
// where the daemon and the simulator are separate processes (DESIGN.md sections 4, 9).
#include <signal.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "drivers/mock/can_broker.hpp"
#include "rt/log.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Mock CAN bus: forwards each struct can_frame from one client to all others"};
  std::string path;
  std::string level = "info";
  app.add_option("path", path, "AF_UNIX SOCK_SEQPACKET socket to listen on")->required();
  app.add_option("--log-level", level, "trace|debug|info|warn|error|critical|off");
  CLI11_PARSE(app, argc, argv);

  const auto parsed = scooter::rt::parse_log_level(level);
  if (!parsed) {
    std::fprintf(stderr,
                 "scooter-canbus: --log-level '%s': expected one of "
                 "trace|debug|info|warn|error|critical|off\n",
                 level.c_str());
    return 2;
  }
  scooter::rt::setup_logging(*parsed);

  // Block the stop signals before the broker thread exists so only sigwait sees them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  try {
    scooter::drivers::mock::CanBroker broker(path);
    broker.start();
    spdlog::info("scooter-canbus: listening on {}", path);
    int signal_number = 0;
    sigwait(&stop_signals, &signal_number);
    broker.stop();
    const auto s = broker.stats();
    spdlog::info(
        "scooter-canbus: stopped by signal {}: {} clients, {} frames in, {} forwarded, "
        "{} malformed, {} dropped",
        signal_number, s.clients_accepted, s.frames_received, s.frames_forwarded, s.malformed,
        s.dropped);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooter-canbus: %s\n", e.what());
    return 1;
  }
  return 0;
}
