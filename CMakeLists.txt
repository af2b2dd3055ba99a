# scooterd: the navigation daemon of a stereo teach-and-repeat scooter.
# One project; each top-level folder is a library target of its own (DESIGN.md section 1).
cmake_minimum_required(VERSION 3.25)
project(scooterd VERSION 0.1.0 DESCRIPTION "Stereo teach-and-repeat navigation daemon"
        LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SCOOTER_WERROR "Treat compiler warnings as errors (CI)" OFF)
option(SCOOTER_BUILD_TESTS "Build the tests" ON)
option(SCOOTER_BUILD_BENCH "Build the benchmarks" ON)
set(SCOOTER_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")

include(GNUInstallDirs)
include(cmake/Warnings.cmake)
include(cmake/Sanitizers.cmake)
include(cmake/Dependencies.cmake)

# Version and build information for --version.
configure_file(cmake/version.hpp.in ${PROJECT_BINARY_DIR}/generated/scooter_version.hpp @ONLY)

# The layers, in dependency order. A folder joins the build once it has a CMakeLists.txt.
foreach(layer config rt drivers estimation planning sim app)
  if(EXISTS ${PROJECT_SOURCE_DIR}/${layer}/CMakeLists.txt)
    add_subdirectory(${layer})
  endif()
endforeach()

if(SCOOTER_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
elseif(SCOOTER_FUZZ)
  add_subdirectory(tests/fuzz)  # the fuzz build (scripts/fuzz) has no other tests
endif()

include(cmake/Packaging.cmake)
