# rt: the fixed-rate executive and what it stands on (logging, clocks, statistics, RT set-up,
# sd_notify, signals, hand-over buffers). It does not depend on config/: it takes option structs.
scooter_add_library(rt
  SOURCES
    clock.cpp
    executive.cpp
    histogram.cpp
    log.cpp
    overrun_warner.cpp
    rt_setup.cpp
    sd_notify.cpp
    signals.cpp
    atomic_file.cpp
    crc32.cpp
  DEPS
    spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads)
