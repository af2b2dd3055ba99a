# drivers: hardware interfaces and their backends (DESIGN.md sections 4-6).
scooter_add_library(drivers
  SOURCES
    gpio_debounce.cpp
    gpio_lines.cpp
    gpiod/gpiod_api.cpp
    gpiod/gpiod_lines.cpp
    mock/gpio_mock.cpp
    mock/shm_frame_ring.cpp
    mock/shm_frame_writer.cpp
    mock/shm_object.cpp
    mock/shm_stereo_camera.cpp
  DEPS
    scooter::rt PkgConfig::GPIOD opencv_core Threads::Threads)
