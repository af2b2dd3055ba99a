# estimation: pure computation on numbers (no OS or driver headers). This part: the
# stereo stage (edge-point matching, object points, range profile, dense disparity,
# calibration and rectification).
scooter_add_library(estimation
  SOURCES
    stereo_params.cpp
    edge_stereo.cpp
    object_points.cpp
    range_profile.cpp
    rectification.cpp
    dense_disparity.cpp
    stereo_pipeline.cpp
  DEPS
    Eigen3::Eigen opencv_core opencv_imgproc opencv_calib3d)

# Programs built on the stereo stage (file I/O lives there, not in the library).
add_subdirectory(tools)
