# Gaze selection time at 1k, 10k and 100k map points in range, against the stage budget and
# an exhaustive fine-grid search over psi in the same run.
scooter_add_executable(gaze_bench SOURCES gaze_bench.cpp DEPS scooter::gaze)
