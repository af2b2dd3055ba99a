# Hardware-in-the-loop style tests: separate processes talking over the mock buses.
add_executable(can_hil_peer can_hil_peer.cpp)
scooter_target_defaults(can_hil_peer)
target_link_libraries(can_hil_peer PRIVATE scooter::drivers)

add_executable(can_hil_test can_hil_test.cpp)
scooter_target_defaults(can_hil_test)
add_test(NAME CanHil.TwoProcessesExchangeFramesThroughAScooterCanbusProcess
         COMMAND can_hil_test $<TARGET_FILE:scooter-canbus> $<TARGET_FILE:can_hil_peer>)
set_tests_properties(CanHil.TwoProcessesExchangeFramesThroughAScooterCanbusProcess
                     PROPERTIES LABELS "hil" TIMEOUT 240)
