# The visual-map EKF (issue 10 item 5): one update against the interpolated map trained on the
# relocalize grid of lab, beside one 001 localization (VisualMap::localize) of the same image, and
# with --seeds, the filter-vs-odometry table along the lawn-mower path (docs/results.md).
if(TARGET benchmark::benchmark)
  scooter_add_executable(visual_map_filter_bench SOURCES visual_map_filter_bench.cpp
                         DEPS scooter::sim_runner benchmark::benchmark)
  target_compile_definitions(visual_map_filter_bench PRIVATE SCOOTER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
