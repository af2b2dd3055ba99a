# app: the daemon's core (modes, health policy, the stages wired together), scooterd and
# scooterctl. scooter-sim links this same core with the sim library.
scooter_add_library(app
  SOURCES
    health.cpp
    mode_machine.cpp
  DEPS
    scooter::rt)
