# Every dependency is a Debian package (DESIGN.md section 2). A missing one stops
# configure and names the package to install (scripts/setup installs them all).
find_package(PkgConfig REQUIRED)

macro(scooter_find_package name debian)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR "scooterd needs ${name}: install the Debian package '${debian}' "
                        "(apt-get install ${debian}, or run scripts/setup)")
  endif()
endmacro()

macro(scooter_find_pkgconfig prefix module debian)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET ${module})
  if(NOT ${prefix}_FOUND)
    message(FATAL_ERROR "scooterd needs ${module}: install the Debian package '${debian}' "
                        "(apt-get install ${debian}, or run scripts/setup)")
  endif()
endmacro()

scooter_find_package(Threads libc6-dev)
scooter_find_package(Eigen3 libeigen3-dev 3.4 NO_MODULE)
scooter_find_package(OpenCV libopencv-dev 4.5 COMPONENTS core imgproc imgcodecs calib3d features2d)
# The daemon's PNG and JPEG (drivers/image_codec.*): libpng and libjpeg directly, not
# imgcodecs, which loads some 140 libraries (issue 8's memory budget).
scooter_find_package(PNG libpng-dev)
scooter_find_package(JPEG libjpeg-dev)
scooter_find_package(tomlplusplus libtomlplusplus-dev)
scooter_find_package(nlohmann_json nlohmann-json3-dev 3.10)
scooter_find_package(spdlog libspdlog-dev)
scooter_find_package(CLI11 libcli11-dev)
scooter_find_pkgconfig(GPIOD libgpiod libgpiod-dev)
scooter_find_pkgconfig(SYSTEMD libsystemd libsystemd-dev)
if(NOT EXISTS /usr/include/linux/videodev2.h OR NOT EXISTS /usr/include/linux/can.h)
  message(FATAL_ERROR "scooterd needs the kernel UAPI headers: install 'linux-libc-dev'")
endif()
if(SCOOTER_BUILD_TESTS)
  scooter_find_package(GTest googletest)
endif()
if(SCOOTER_BUILD_BENCH)
  scooter_find_package(benchmark libbenchmark-dev)
endif()
