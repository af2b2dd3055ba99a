// scooterctl teleop (see scooterctl_teleop.hpp): key decoding, the set point, and the raw-mode
// terminal session, which restores the terminal on every way out (return, exception, signal).
#include "app/scooterctl_teleop.hpp"

#include <fmt/format.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace scooter::app {
namespace {

using Clock = std::chrono::steady_clock;

constexpr auto kDeadMan = std::chrono::milliseconds(300);
constexpr auto kReplyTimeout = std::chrono::milliseconds(1000);

termios g_saved_terminal{};
volatile std::sig_atomic_t g_terminal_raw = 0;

void restore_terminal() {
  if (g_terminal_raw != 0) {
    tcsetattr(STDIN_FILENO, TCSAFLUSH, &g_saved_terminal);
    g_terminal_raw = 0;
  }
}

extern "C" void restore_and_reraise(int signal_number) {
  restore_terminal();  // tcsetattr is async-signal-safe
  std::signal(signal_number, SIG_DFL);
  std::raise(signal_number);
}

constexpr int kSignals[] = {SIGINT, SIGTERM, SIGHUP, SIGQUIT};

// Raw mode for the lifetime of the object: no line buffering, no echo, no signals from keys
// (Ctrl-C arrives as a byte and quits cleanly). Output processing stays on, so "\n" works.
class RawTerminal {
 public:
  RawTerminal() {
    if (tcgetattr(STDIN_FILENO, &g_saved_terminal) != 0) {
      throw std::runtime_error(
          fmt::format("teleop: cannot read the terminal settings: {}", std::strerror(errno)));
    }
    termios raw = g_saved_terminal;
    raw.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO | ISIG | IEXTEN));
    raw.c_iflag &= static_cast<tcflag_t>(~(IXON | ICRNL));
    raw.c_cc[VMIN] = 0;
    raw.c_cc[VTIME] = 0;
    for (const int s : kSignals) std::signal(s, restore_and_reraise);
    if (tcsetattr(STDIN_FILENO, TCSAFLUSH, &raw) != 0) {
      throw std::runtime_error(
          fmt::format("teleop: cannot set raw mode: {}", std::strerror(errno)));
    }
    g_terminal_raw = 1;
  }
  ~RawTerminal() {
    restore_terminal();
    for (const int s : kSignals) std::signal(s, SIG_DFL);
  }
  RawTerminal(const RawTerminal&) = delete;
  RawTerminal& operator=(const RawTerminal&) = delete;
};

void show(std::string_view text) {
  std::fputs(fmt::format("\r\x1b[K{}", text).c_str(), stdout);
  std::fflush(stdout);
}

}  // namespace

std::vector<TeleopKey> decode_keys(std::string_view bytes, std::string& pending) {
  std::string input = pending + std::string(bytes);
  pending.clear();
  std::vector<TeleopKey> keys;
  for (size_t i = 0; i < input.size(); ++i) {
    const char c = input[i];
    if (c == '\x1b') {
      if (i + 1 >= input.size()) {
        // A lone ESC at the end: the start of a sequence cut off, or the ESC key. A terminal
        // sends a whole sequence in one write, so an ESC alone in its read is the key.
        if (input.size() == 1) {
          keys.push_back(TeleopKey::kQuit);
        } else {
          pending = "\x1b";
        }
        break;
      }
      const char next = input[i + 1];
      if (next != '[' && next != 'O') {
        keys.push_back(TeleopKey::kQuit);
        continue;
      }
      if (i + 2 >= input.size()) {
        pending = input.substr(i);
        break;
      }
      switch (input[i + 2]) {
        case 'A':
          keys.push_back(TeleopKey::kFaster);
          break;
        case 'B':
          keys.push_back(TeleopKey::kSlower);
          break;
        case 'C':
          keys.push_back(TeleopKey::kRight);
          break;
        case 'D':
          keys.push_back(TeleopKey::kLeft);
          break;
        default:
          break;  // another key's sequence: ignored
      }
      i += 2;
      continue;
    }
    switch (c) {
      case 'w':
      case 'W':
        keys.push_back(TeleopKey::kFaster);
        break;
      case 's':
      case 'S':
        keys.push_back(TeleopKey::kSlower);
        break;
      case 'a':
      case 'A':
        keys.push_back(TeleopKey::kLeft);
        break;
      case 'd':
      case 'D':
        keys.push_back(TeleopKey::kRight);
        break;
      case ' ':
        keys.push_back(TeleopKey::kHalt);
        break;
      case 'c':
      case 'C':
        keys.push_back(TeleopKey::kCenter);
        break;
      case 'q':
      case 'Q':
      case '\x03':
      case '\x04':
        keys.push_back(TeleopKey::kQuit);
        break;
      default:
        break;
    }
  }
  return keys;
}

TeleopSetpoint apply_key(TeleopSetpoint p, TeleopKey key, const TeleopSteps& steps) {
  switch (key) {
    case TeleopKey::kFaster:
      p.speed_m_s += steps.speed_step_m_s;
      break;
    case TeleopKey::kSlower:
      p.speed_m_s -= steps.speed_step_m_s;
      break;
    case TeleopKey::kLeft:
      p.steering_deg += steps.steering_step_deg;
      break;
    case TeleopKey::kRight:
      p.steering_deg -= steps.steering_step_deg;
      break;
    case TeleopKey::kHalt:
      p.speed_m_s = 0.0;
      break;
    case TeleopKey::kCenter:
      p.steering_deg = 0.0;
      break;
    case TeleopKey::kQuit:
      break;
  }
  p.speed_m_s = std::clamp(p.speed_m_s, -steps.max_speed_m_s, steps.max_speed_m_s);
  p.steering_deg = std::clamp(p.steering_deg, -steps.max_steering_deg, steps.max_steering_deg);
  // Steps of 0.1 summed up drift off the grid (0.30000000000000004): round to 1e-6.
  p.speed_m_s = std::round(p.speed_m_s * 1e6) / 1e6;
  p.steering_deg = std::round(p.steering_deg * 1e6) / 1e6;
  return p;
}

int run_teleop(ControlClient& client, const TeleopSteps& steps) {
  if (isatty(STDIN_FILENO) == 0) {
    std::fprintf(stderr, "scooterctl: teleop needs a terminal on standard input\n");
    return kCtlUsage;
  }
  auto send = [&](const TeleopSetpoint& p) -> std::string {
    nlohmann::json request = {
        {"cmd", "teleop"}, {"speed", p.speed_m_s}, {"steering_deg", p.steering_deg}};
    const nlohmann::json reply = client.request(request, kReplyTimeout);
    if (reply.value("ok", false)) return "ok";
    return reply.value("error", std::string("refused"));
  };

  RawTerminal terminal;
  std::fputs(
      "teleop: arrows or w/a/s/d drive, space halts, c centers, q quits; the scooter stops "
      "300 ms after the last key\n",
      stdout);
  TeleopSetpoint setpoint;
  std::string pending;
  std::string last_reply = "no request sent yet";
  Clock::time_point last_key = Clock::now();
  bool driving = false;
  auto render = [&] {
    show(fmt::format("speed {:+.2f} m/s  steering {:+.0f} deg  | {}", setpoint.speed_m_s,
                     setpoint.steering_deg, last_reply));
  };
  render();
  try {
    for (;;) {
      pollfd p{STDIN_FILENO, POLLIN, 0};
      const int ready = poll(&p, 1, 50);
      if (ready < 0 && errno != EINTR) break;
      std::vector<TeleopKey> keys;
      if (ready > 0) {
        char bytes[64];
        const ssize_t n = read(STDIN_FILENO, bytes, sizeof(bytes));
        if (n == 0) break;  // the terminal went away
        if (n > 0) keys = decode_keys(std::string_view(bytes, static_cast<size_t>(n)), pending);
      }
      if (!keys.empty()) {
        bool quit = false;
        for (const TeleopKey k : keys) {
          if (k == TeleopKey::kQuit) quit = true;
          setpoint = apply_key(setpoint, k, steps);
        }
        if (quit) break;
        last_key = Clock::now();
        driving = true;
        last_reply = send(setpoint);
        render();
      } else if (driving && Clock::now() - last_key > kDeadMan) {
        // The daemon stopped the scooter on its own by now; start again from standstill.
        setpoint.speed_m_s = 0.0;
        driving = false;
        last_reply = "no key for 300 ms: stopped";
        render();
      }
    }
    setpoint.speed_m_s = 0.0;
    send(setpoint);
  } catch (const Unreachable& e) {
    restore_terminal();
    std::fprintf(stderr, "\nscooterctl: %s\n", e.what());
    return kCtlUnreachable;
  }
  std::fputs("\n", stdout);
  return kCtlOk;
}

}  // namespace scooter::app
