# drivers: hardware interfaces (top of this folder) and their backends (DESIGN.md sections
# 4-6): real Linux drivers in v4l2/, socketcan/, gpiod/; stand-ins in mock/.
scooter_add_library(drivers
  SOURCES
    can_bus.cpp
    can_protocol.cpp
    candump_log.cpp
    image_codec.cpp
    recorder.cpp
    replay/recording.cpp
    replay/replay_can_bus.cpp
    replay/replay_stereo_camera.cpp
    socketcan/socketcan_bus.cpp
    socketcan/socketcan_syscalls.cpp
    mock/can_broker.cpp
    mock/can_unix.cpp
    mock/can_loopback.cpp
    stereo_camera_factory.cpp
    v4l2/frame_pairer.cpp
    v4l2/v4l2_device.cpp
    v4l2/v4l2_device_list.cpp
    v4l2/v4l2_formats.cpp
    v4l2/v4l2_stereo_camera.cpp
    v4l2/v4l2_system.cpp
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
    scooter::rt PkgConfig::GPIOD Threads::Threads opencv_core PNG::PNG JPEG::JPEG
    nlohmann_json::nlohmann_json spdlog::spdlog)

# scooter-canbus: the mock CAN bus broker (DESIGN.md section 4).
scooter_add_executable(scooter-canbus
  SOURCES mock/can_broker_main.cpp
  DEPS scooter::drivers CLI11::CLI11
  INSTALL)

# scooter-cameras: lists the V4L2 devices with their formats, sizes and rates.
scooter_add_executable(scooter-cameras
  SOURCES v4l2/tools/scooter_cameras.cpp
  DEPS scooter::drivers CLI11::CLI11
  INSTALL)
