# rt_latency: wake-up latency of the executive at 1 kHz against cyclictest in the same run.
scooter_add_executable(rt_latency SOURCES rt_latency.cpp DEPS scooter::rt CLI11::CLI11)
# GCC 12 reports a false -Wnull-dereference inside CLI11's inlined std::string code.
target_compile_options(rt_latency PRIVATE -Wno-null-dereference)
