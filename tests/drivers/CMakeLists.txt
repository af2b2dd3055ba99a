# Driver tests: each real driver through its seam against a fake that keeps real state,
# and the mock backends.
scooter_add_gtest(drivers_can_loopback_test SOURCES can_loopback_test.cpp LIBS scooter::drivers)
