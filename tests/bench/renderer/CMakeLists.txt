# Renderer benchmark: one 640x480 stereo pair per shipped world against the cost of
# rectifying the same pair (cv::remap) and of matching it (cv::StereoBM), one core.
scooter_add_executable(bench_renderer SOURCES renderer_bench.cpp
                       DEPS scooter::sim opencv_calib3d)
