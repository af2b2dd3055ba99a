# Landmarks (issue 9): accuracy on the simulator's worlds against their ground truth
# (docs/results.md) and the extraction time beside cv::StereoBM (docs/performance.md).
scooter_add_executable(landmark_accuracy SOURCES landmark_accuracy.cpp
                       DEPS scooter::sim_runner opencv_imgcodecs)
target_compile_definitions(landmark_accuracy PRIVATE SCOOTER_SOURCE_ROOT="${PROJECT_SOURCE_DIR}")
scooter_add_executable(landmark_bench SOURCES landmark_bench.cpp
                       DEPS scooter::sim_runner opencv_calib3d)
target_compile_definitions(landmark_bench PRIVATE SCOOTER_SOURCE_ROOT="${PROJECT_SOURCE_DIR}")
# The whole landmark step of the localize stage per pair, whole-image vs region-of-interest dense
# disparity, beside cv::StereoBM and against the 5 ms localize budget (docs/performance.md).
scooter_add_executable(landmark_step_bench SOURCES landmark_step_bench.cpp
                       DEPS scooter::sim_runner opencv_calib3d)
target_compile_definitions(landmark_step_bench PRIVATE SCOOTER_SOURCE_ROOT="${PROJECT_SOURCE_DIR}")
