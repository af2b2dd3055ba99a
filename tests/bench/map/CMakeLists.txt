# Map integration + range-profile localization per observation at 1k, 10k, 100k points.
scooter_add_executable(bench_map SOURCES map_bench.cpp DEPS scooter::estimation)
