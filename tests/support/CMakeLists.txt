# Test support. scooter_alloc_guard replaces operator new/delete in the test binary that
# links it; it is an OBJECT library so the replacement operators are always linked in.
add_library(scooter_alloc_guard OBJECT alloc_guard.cpp)
scooter_target_defaults(scooter_alloc_guard)
target_link_libraries(scooter_alloc_guard PUBLIC GTest::gtest)
