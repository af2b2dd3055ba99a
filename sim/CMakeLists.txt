# sim: the simulated scooter — world files, stereo renderer, tricycle plant, the simulated
# person and ground truth (DESIGN.md section 9). Deterministic, stepped by the caller.
scooter_add_library(sim
  SOURCES
    geometry.cpp
    world.cpp
    ground_truth.cpp
    texture.cpp
    renderer.cpp
    plant.cpp
    person.cpp
    mock_ecu.cpp
    sim_camera.cpp
    fault_schedule.cpp
  DEPS
    scooter::drivers Eigen3::Eigen opencv_core opencv_imgproc fmt::fmt
  PRIVATE_DEPS
    tomlplusplus::tomlplusplus)

# scooter-sim: the daemon's core (app) against the simulated scooter. The lockstep runner is a
# library of its own so that tests run exactly what the program runs.
add_library(scooter_sim_runner STATIC scooter_sim/lockstep.cpp scooter_sim/replay.cpp scooter_sim/report.cpp
            scooter_sim/serve.cpp scooter_sim/relocalize.cpp
            scooter_sim/visual_map_filter_run.cpp scooter_sim/explore_run.cpp)
add_library(scooter::sim_runner ALIAS scooter_sim_runner)
scooter_target_defaults(scooter_sim_runner)
target_link_libraries(scooter_sim_runner PUBLIC scooter::sim scooter::app nlohmann_json::nlohmann_json
                      opencv_imgcodecs)

scooter_add_executable(scooter-sim
  SOURCES scooter_sim/scooter_sim_main.cpp
  DEPS scooter::sim_runner CLI11::CLI11
  INSTALL)

install(DIRECTORY worlds/ DESTINATION ${CMAKE_INSTALL_DATADIR}/scooterd/worlds
        FILES_MATCHING PATTERN "*.toml" PATTERN "README.md")
