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
  DEPS
    Eigen3::Eigen opencv_core opencv_imgproc fmt::fmt
  PRIVATE_DEPS
    tomlplusplus::tomlplusplus)

install(DIRECTORY worlds/ DESTINATION ${CMAKE_INSTALL_DATADIR}/scooterd/worlds
        FILES_MATCHING PATTERN "*.toml" PATTERN "README.md")
