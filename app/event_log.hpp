// Turning the loop's events, status and statistics into log lines and the systemd status
// text. Called from ordinary threads, never from the loop.
#pragma once

#include <string>

#include "app/daemon.hpp"
#include "rt/executive_stats.hpp"

namespace scooter::app {

// "health lost: odometry stale (brake-and-latch) in REPEAT", "mode IDLE -> FAULT (CAN fault)".
std::string describe(const DaemonEvent& event);
void log_event(const DaemonEvent& event);

// systemd STATUS=: "IDLE, 1234 cycles, odometry 3 ms old" or "FAULT: CAN fault".
std::string status_line(const DaemonStatus& status);
// The fault text of a REPEAT that ended outside the goal tolerance (Daemon::missed_goal()).
std::string missed_goal_message(double miss_m, double tolerance_m);

// One line per stage: budget, p50, p99, max, overruns, skips; then the loop's figures.
std::string format_stats(const rt::ExecutiveStats& stats);
void log_stats(const rt::ExecutiveStats& stats);

}  // namespace scooter::app
