# Tests: unit/ (pure computation), drivers/ (drivers through their seams), scenario/
# (in-process simulation), hil/ (separate processes), fuzz/, bench/ (benchmarks, not tests).
include(GoogleTest)

# scooter_add_gtest(name SOURCES ... [LIBS ...] [LABELS ...])
# One gtest binary; every TEST becomes its own ctest entry carrying LABELS.
# Binaries labelled "concurrency" are also built by the tsan preset's concurrency_tests target.
function(scooter_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  scooter_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  # gtest_discover_tests flattens a list value: escape the separators of several labels.
  string(REPLACE ";" "\\;" labels "${ARG_LABELS}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 DISCOVERY_MODE PRE_TEST
                       PROPERTIES LABELS "${labels}" TIMEOUT ${ARG_TIMEOUT}
                                  ENVIRONMENT "SCOOTER_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  if("concurrency" IN_LIST ARG_LABELS)
    set_property(GLOBAL APPEND PROPERTY SCOOTER_CONCURRENCY_TESTS ${name})
  endif()
endfunction()

foreach(dir support unit drivers scenario hil packaging fuzz bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

get_property(concurrency_tests GLOBAL PROPERTY SCOOTER_CONCURRENCY_TESTS)
add_custom_target(concurrency_tests)
if(concurrency_tests)
  add_dependencies(concurrency_tests ${concurrency_tests})
endif()
