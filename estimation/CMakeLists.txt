# estimation: pure computation on numbers (no OS or driver headers): the stereo stage
# (edge-point matching, object points, range profile, dense disparity, vertical segments,
# calibration and rectification), motion model, object map, viewpoint history, range-profile
# localization, map file format, reference planes and landmarks (Moon et al., issue 9); the
# appearance-based visual map (attention operator, tracked landmarks, pose without a prior) and
# its interpolated form with the pose EKF (Sim and Dudek 003).
scooter_add_library(estimation
  SOURCES
    stereo_params.cpp
    edge_stereo.cpp
    object_points.cpp
    range_profile.cpp
    rectification.cpp
    stereo_calibration.cpp
    dense_disparity.cpp
    vertical_segments.cpp
    stereo_pipeline.cpp
    motion_model.cpp
    odometry_decoder.cpp
    object_map.cpp
    viewpoint_history.cpp
    range_profile_localizer.cpp
    view_change_gate.cpp
    map_file.cpp
    reference_planes.cpp
    landmarks.cpp
    landmark_localizer.cpp
    attention.cpp
    visual_map.cpp
    visual_map_file.cpp
    visual_map_filter.cpp
  DEPS
    scooter::rt Eigen3::Eigen opencv_core opencv_imgproc opencv_calib3d)

# Programs built on the stereo stage (file I/O lives there, not in the library).
add_subdirectory(tools)
# The dense SAD's row loops rely on GCC's loop vectorizer, which -O2 (RelWithDebInfo) runs with
# its "very cheap" cost model only; -O3 lets it vectorize loops of any trip count.
set_source_files_properties(dense_disparity.cpp PROPERTIES COMPILE_OPTIONS "-O3")
