# drivers: hardware interfaces and their backends (DESIGN.md sections 4-6).
scooter_add_library(drivers
  SOURCES
    stereo_camera_factory.cpp
    v4l2/frame_pairer.cpp
    v4l2/v4l2_device.cpp
    v4l2/v4l2_device_list.cpp
    v4l2/v4l2_formats.cpp
    v4l2/v4l2_stereo_camera.cpp
    v4l2/v4l2_system.cpp
  DEPS
    scooter::rt opencv_core opencv_imgcodecs)

# scooter-cameras: lists the V4L2 devices with their formats, sizes and rates.
scooter_add_executable(scooter-cameras
  SOURCES v4l2/tools/scooter_cameras.cpp
  DEPS scooter::drivers CLI11::CLI11
  INSTALL)
# GCC 12 reports a false -Wnull-dereference inside CLI11 2.1's inlined string splitting.
set_source_files_properties(v4l2/tools/scooter_cameras.cpp PROPERTIES
  COMPILE_OPTIONS -Wno-null-dereference)
