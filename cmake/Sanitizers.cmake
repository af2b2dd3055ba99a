# Sanitizer builds (presets asan and tsan) apply to every target, dependencies included.
# SCOOTER_FUZZ (clang only, see scripts/fuzz) adds libFuzzer coverage to every target and
# implies ASan + UBSan; the fuzz targets themselves link -fsanitize=fuzzer (tests/fuzz/).
option(SCOOTER_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)
if(SCOOTER_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SCOOTER_FUZZ=ON needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: "
                        "configure with -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14")
  endif()
  if(NOT SCOOTER_SANITIZE)
    set(SCOOTER_SANITIZE "address,undefined")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(SCOOTER_SANITIZE)
  add_compile_options(-fsanitize=${SCOOTER_SANITIZE} -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${SCOOTER_SANITIZE})
endif()
