# drivers: hardware interfaces (top of this folder) and their backends in subfolders.
scooter_add_library(drivers
  SOURCES
    mock/can_loopback.cpp
  DEPS
    scooter::rt opencv_core)
