# Plan times of the Hybrid-A* planner on grids built from the shipped worlds, against a plain
# 8-connected grid A* on the same grid in the same run (docs/performance.md). Google Benchmark
# is found only when benchmarks are built (not in the sanitizer presets).
if(TARGET benchmark::benchmark)
  scooter_add_executable(planner_bench SOURCES planner_bench.cpp
                         DEPS scooter::planning scooter::sim benchmark::benchmark)
  target_compile_definitions(planner_bench PRIVATE SCOOTER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# Diagnostic (not a benchmark): the repeat planner on a saved teach map, with a picture.
scooter_add_executable(repeat_plan_probe SOURCES repeat_plan_probe.cpp
                       DEPS scooter::app scooter::sim opencv_imgcodecs opencv_imgproc)
