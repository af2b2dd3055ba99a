# Map integration + range-profile localization per observation at 1k, 10k, 100k points.
scooter_add_executable(bench_map SOURCES map_bench.cpp DEPS scooter::estimation)
# Range-profile localization alone on the simulator's worlds (map at true poses): fix error
# and the consistency of the fix covariance.
scooter_add_executable(sim_localization_accuracy SOURCES sim_localization_accuracy.cpp DEPS scooter::sim_runner)
target_compile_definitions(sim_localization_accuracy PRIVATE SCOOTER_SOURCE_ROOT="${PROJECT_SOURCE_DIR}")
