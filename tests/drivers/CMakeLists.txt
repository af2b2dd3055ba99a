# Driver tests: each real driver through its seam against a fake that keeps real state,
# and the mock backends.
scooter_add_gtest(drivers_can_protocol_test
  SOURCES can_protocol_test.cpp can_dbc_test.cpp
  LIBS scooter::drivers)
scooter_add_gtest(drivers_can_loopback_test SOURCES can_loopback_test.cpp LIBS scooter::drivers)
