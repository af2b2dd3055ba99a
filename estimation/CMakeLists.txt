# estimation: pure computation on numbers (no OS or driver headers): motion model,
# object map, viewpoint history, range-profile localization, map file format.
scooter_add_library(estimation
  SOURCES
    motion_model.cpp
    odometry_decoder.cpp
    object_map.cpp
    viewpoint_history.cpp
    range_profile_localizer.cpp
    map_file.cpp
  DEPS
    Eigen3::Eigen)
