# rt: the fixed-rate executive and what it stands on (logging, clocks, hand-over buffers).
scooter_add_library(rt
  SOURCES
    log.cpp
    atomic_file.cpp
  DEPS
    spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads)
