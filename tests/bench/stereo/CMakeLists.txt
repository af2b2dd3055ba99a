# The stereo stage beside cv::StereoBM on the same 640x480 pair, in the same run.
scooter_add_executable(stereo_bench SOURCES stereo_bench.cpp DEPS scooter::estimation)
# The accuracy table of docs/results.md (ray-cast rooms against their ground truth).
scooter_add_executable(stereo_accuracy SOURCES stereo_accuracy.cpp DEPS scooter::estimation)
# The same stage on the simulator's worlds against their true surfaces (docs/results.md).
scooter_add_executable(sim_stereo_accuracy SOURCES sim_stereo_accuracy.cpp DEPS scooter::sim_runner opencv_imgcodecs)
target_compile_definitions(sim_stereo_accuracy PRIVATE SCOOTER_SOURCE_ROOT="${PROJECT_SOURCE_DIR}")
# Vertical segments: extraction + matching beside cv::StereoBM, and their accuracy at the true
# edges of ray-cast rooms (docs/performance.md, docs/results.md).
scooter_add_executable(segments_accuracy SOURCES segments_accuracy.cpp DEPS scooter::estimation)
scooter_add_executable(segments_bench SOURCES segments_bench.cpp DEPS scooter::estimation)
