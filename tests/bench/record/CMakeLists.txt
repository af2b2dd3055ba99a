# What recording costs the loop (per cycle, against the same cycle unrecorded) and what the
# writer thread spends per stereo pair.
scooter_add_executable(bench_record SOURCES record_bench.cpp DEPS scooter::drivers)
