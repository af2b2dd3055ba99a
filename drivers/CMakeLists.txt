# drivers: hardware interfaces and their backends (real Linux drivers and mocks).
scooter_add_library(drivers
  SOURCES
    can_bus.cpp
    can_protocol.cpp
    socketcan/socketcan_bus.cpp
    socketcan/socketcan_syscalls.cpp
    mock/can_broker.cpp
    mock/can_unix.cpp
    mock/can_loopback.cpp
  DEPS
    scooter::rt Threads::Threads opencv_core)

scooter_add_executable(scooter-canbus
  SOURCES mock/can_broker_main.cpp
  DEPS scooter::drivers CLI11::CLI11
  INSTALL)
