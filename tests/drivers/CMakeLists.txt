# Driver tests: each real driver through its seam against a fake that keeps real state,
# and the mock backends.
scooter_add_gtest(drivers_can_protocol_test
  SOURCES can_protocol_test.cpp can_dbc_test.cpp
  LIBS scooter::drivers)
scooter_add_gtest(drivers_can_loopback_test SOURCES can_loopback_test.cpp LIBS scooter::drivers)


scooter_add_gtest(drivers_socketcan_test
  SOURCES socketcan_test.cpp fake_socketcan_kernel.cpp
  LIBS scooter::drivers)

scooter_add_gtest(drivers_can_mock_bus_test
  SOURCES can_mock_bus_test.cpp
  LIBS scooter::drivers
  LABELS unit concurrency
  TIMEOUT 120)

# The real backend on vcan0: skipped (exit 77) where the kernel has no CAN.
add_executable(socketcan_vcan_test socketcan_vcan_test.cpp)
scooter_target_defaults(socketcan_vcan_test)
target_link_libraries(socketcan_vcan_test PRIVATE scooter::drivers)
add_test(NAME CanSocketCanVcan.RealBackendOnVcan0 COMMAND socketcan_vcan_test)
set_tests_properties(CanSocketCanVcan.RealBackendOnVcan0
                     PROPERTIES SKIP_RETURN_CODE 77 LABELS "drivers" TIMEOUT 60)
