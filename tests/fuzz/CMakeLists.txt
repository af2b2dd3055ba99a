# Fuzz targets (issue 8 item 7): one per parser of outside input, each with a seed corpus in
# corpus/<target>/. With SCOOTER_FUZZ=ON (clang, scripts/fuzz) they are libFuzzer programs
# under ASan + UBSan; in the ordinary builds the same code is linked with replay_main.cpp
# and replays its seed corpus as a test (label "fuzz"), so the seeds keep every invariant.
add_custom_target(fuzzers)

# scooter_add_fuzzer(name SOURCES ... LIBS ...): target fuzz_<name>, corpus corpus/<name>/.
function(scooter_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  set(target fuzz_${name})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(NOT IS_DIRECTORY ${corpus})
    message(FATAL_ERROR "fuzz target ${name}: seed corpus ${corpus} is missing")
  endif()
  if(SCOOTER_FUZZ)
    add_executable(${target} ${ARG_SOURCES})
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${target} ${ARG_SOURCES} replay_main.cpp)
    add_test(NAME fuzz.${name}.seed_corpus COMMAND ${target} ${corpus})
    set_tests_properties(fuzz.${name}.seed_corpus PROPERTIES LABELS fuzz TIMEOUT 120)
  endif()
  scooter_target_defaults(${target})
  target_link_libraries(${target} PRIVATE ${ARG_LIBS})
  add_dependencies(fuzzers ${target})
endfunction()

scooter_add_fuzzer(config_loader SOURCES config_loader_fuzz.cpp LIBS scooter::config)
scooter_add_fuzzer(world_loader SOURCES world_loader_fuzz.cpp LIBS scooter::sim)
scooter_add_fuzzer(map_loader SOURCES map_loader_fuzz.cpp LIBS scooter::estimation)
scooter_add_fuzzer(can_receiver SOURCES can_receiver_fuzz.cpp LIBS scooter::drivers)
scooter_add_fuzzer(control_request SOURCES control_request_fuzz.cpp LIBS scooter::app)
