# Compiler warnings for our own targets: scooter_target_defaults(target).
function(scooter_target_defaults target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Wunused
    -Woverloaded-virtual -Wdouble-promotion -Wformat=2
    -Wimplicit-fallthrough -Wmisleading-indentation)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")  # g++ only; clang (the fuzz build) lacks them
    target_compile_options(${target} PRIVATE -Wduplicated-cond -Wlogical-op)
  endif()
  if(SCOOTER_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>)
endfunction()

# A library of one layer: scooter_add_library(name SOURCES ... DEPS ...)
# creates target scooter_<name> with alias scooter::<name>.
function(scooter_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(scooter_${name} STATIC ${ARG_SOURCES})
  add_library(scooter::${name} ALIAS scooter_${name})
  scooter_target_defaults(scooter_${name})
  target_link_libraries(scooter_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

# A program: scooter_add_executable(name SOURCES ... DEPS ... [INSTALL])
function(scooter_add_executable name)
  cmake_parse_arguments(ARG "INSTALL" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  scooter_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  if(ARG_INSTALL)
    install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endfunction()
