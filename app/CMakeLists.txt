# app: the daemon's core (modes, health policy, the stages wired together), scooterd and
# scooterctl. scooter-sim links this same core with the sim library.

# scooterctl's client side (connection, reply rendering, teleop keys) and the did-you-mean
# both sides use; apart from the daemon.
scooter_add_library(ctl
  SOURCES control_suggest.cpp scooterctl_client.cpp scooterctl_teleop.cpp
  DEPS fmt::fmt nlohmann_json::nlohmann_json)

scooter_add_library(app
  SOURCES
    black_box.cpp
    control_protocol.cpp
    control_server.cpp
    daemon.cpp
    daemon_explore.cpp
    daemon_options.cpp
    explore_worker.cpp
    event_log.cpp
    health.cpp
    map_store.cpp
    mode_machine.cpp
    pose_trust.cpp
    recording.cpp
    repeat_plan.cpp
    vehicle_link.cpp
    visual_relocalizer.cpp
  DEPS
    scooter::config scooter::drivers scooter::estimation scooter::planning scooter::gaze
    scooter::rt scooter::ctl fmt::fmt
    nlohmann_json::nlohmann_json)

scooter_add_executable(scooterd
  SOURCES scooterd_main.cpp
  DEPS scooter::app CLI11::CLI11
  INSTALL)

scooter_add_executable(scooterctl
  SOURCES scooterctl_main.cpp
  DEPS scooter::ctl CLI11::CLI11
  INSTALL)
