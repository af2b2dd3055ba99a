# Driver tests: each real driver through its seam against a fake that keeps real state,
# and the mock backends.
scooter_add_gtest(drivers_can_protocol_test
  SOURCES can_protocol_test.cpp can_dbc_test.cpp
  LIBS scooter::drivers)
scooter_add_gtest(drivers_can_loopback_test SOURCES can_loopback_test.cpp LIBS scooter::drivers)


scooter_add_gtest(drivers_socketcan_test
  SOURCES socketcan_test.cpp fake_socketcan_kernel.cpp
  LIBS scooter::drivers)

scooter_add_gtest(drivers_can_mock_bus_test
  SOURCES can_mock_bus_test.cpp
  LIBS scooter::drivers
  LABELS unit concurrency
  TIMEOUT 120)

# The real backend on vcan0: skipped (exit 77) where the kernel has no CAN.
add_executable(socketcan_vcan_test socketcan_vcan_test.cpp)
scooter_target_defaults(socketcan_vcan_test)
target_link_libraries(socketcan_vcan_test PRIVATE scooter::drivers)
add_test(NAME CanSocketCanVcan.RealBackendOnVcan0 COMMAND socketcan_vcan_test)
set_tests_properties(CanSocketCanVcan.RealBackendOnVcan0
                     PROPERTIES SKIP_RETURN_CODE 77 LABELS "drivers" TIMEOUT 60)

# Driver tests: each driver runs against a fake behind its seam (no device needed).

# The fake V4L2 device behind the V4l2System seam.
add_library(v4l2_fake STATIC v4l2_fake_device.cpp)
scooter_target_defaults(v4l2_fake)
target_link_libraries(v4l2_fake PUBLIC scooter::drivers opencv_core opencv_imgcodecs)

scooter_add_gtest(v4l2_camera_test
  SOURCES v4l2_camera_lifecycle_test.cpp v4l2_camera_faults_test.cpp v4l2_camera_format_test.cpp
  LIBS v4l2_fake LABELS drivers)
scooter_add_gtest(v4l2_frame_pairer_test SOURCES v4l2_frame_pairer_test.cpp
  LIBS scooter::drivers LABELS drivers)
scooter_add_gtest(v4l2_device_list_test SOURCES v4l2_device_list_test.cpp
  LIBS v4l2_fake LABELS drivers)

# scooter-cameras itself: with no devices it says so and exits 0; --help explains it.
add_test(NAME v4l2_scooter_cameras_no_devices
  COMMAND scooter-cameras --dev ${CMAKE_CURRENT_BINARY_DIR}/no-such-dev)
set_tests_properties(v4l2_scooter_cameras_no_devices PROPERTIES LABELS drivers
  PASS_REGULAR_EXPRESSION "No V4L2 video devices under .*no-such-dev")
add_test(NAME v4l2_scooter_cameras_help COMMAND scooter-cameras --help)
set_tests_properties(v4l2_scooter_cameras_help PROPERTIES LABELS drivers
  PASS_REGULAR_EXPRESSION "by-path")

# A real camera, when one is there: SCOOTER_V4L2_DEVICES=LEFT,RIGHT (or one side-by-side
# device) or /dev/video0. Skips (77) and says why elsewhere.
add_executable(v4l2_hardware_test v4l2_hardware_test.cpp)
scooter_target_defaults(v4l2_hardware_test)
target_link_libraries(v4l2_hardware_test PRIVATE scooter::drivers)
add_test(NAME v4l2_hardware_test COMMAND v4l2_hardware_test)
set_tests_properties(v4l2_hardware_test PROPERTIES LABELS "drivers;hardware"
  SKIP_RETURN_CODE 77 TIMEOUT 60)

# No allocation in the steady state (replaces operator new: a binary of its own).
scooter_add_gtest(v4l2_camera_realtime_test SOURCES v4l2_camera_realtime_test.cpp
  LIBS v4l2_fake LABELS drivers)

# Driver tests: every backend through its seam, with fakes that keep real state.
scooter_add_gtest(gpio_gpiod_test SOURCES gpio_gpiod_test.cpp gpio_fake_chip.cpp
                  LIBS scooter::drivers LABELS drivers)
scooter_add_gtest(gpio_mock_test SOURCES gpio_mock_test.cpp LIBS scooter::drivers LABELS drivers)
scooter_add_gtest(gpio_backend_test SOURCES gpio_backend_test.cpp LIBS scooter::drivers
                  LABELS drivers)
scooter_add_gtest(shm_ring_test SOURCES shm_ring_test.cpp LIBS scooter::drivers LABELS drivers)
# One label only: gtest_discover_tests drops every label after the first of a list.
scooter_add_gtest(shm_concurrency_test SOURCES shm_concurrency_test.cpp LIBS scooter::drivers
                  LABELS concurrency)
scooter_add_gtest(shm_process_test SOURCES shm_process_test.cpp LIBS scooter::drivers
                  LABELS drivers)
scooter_add_gtest(gpio_debounce_test SOURCES gpio_debounce_test.cpp LIBS scooter::drivers
                  LABELS drivers)
scooter_add_gtest(drivers_camera_factory_test SOURCES camera_factory_test.cpp LIBS scooter::drivers)

# Recording and replay (DESIGN.md section 11): the recorder's decorators and writer, the
# replay:DIR backends and their refusal of corrupt recordings, can-utils reading can.log.
scooter_add_gtest(drivers_recorder_test
  SOURCES recorder_test.cpp
  LIBS scooter::drivers scooter_alloc_guard nlohmann_json::nlohmann_json opencv_imgcodecs
  LABELS unit concurrency)
scooter_add_gtest(drivers_replay_test
  SOURCES replay_test.cpp
  LIBS scooter::drivers nlohmann_json::nlohmann_json opencv_imgcodecs
  LABELS concurrency)  # one label only (see above): the tsan preset runs it (the replay's reader)

# PNG and JPEG without imgcodecs (drivers/image_codec.*), checked against OpenCV's codecs.
scooter_add_gtest(drivers_image_codec_test
  SOURCES image_codec_test.cpp
  LIBS scooter::drivers opencv_imgcodecs opencv_imgproc
  LABELS unit)
