# HIL tests: the daemon, the mock CAN bus and the simulator as separate processes.
add_test(NAME hil.scooterd_sigterm
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scooterd_sigterm_test.sh $<TARGET_FILE:scooterd>
                 $<TARGET_FILE:scooter-canbus> ${PROJECT_SOURCE_DIR})
set_tests_properties(hil.scooterd_sigterm PROPERTIES LABELS hil TIMEOUT 60)

add_test(NAME hil.scooterd_camera
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scooterd_camera_test.sh $<TARGET_FILE:scooterd>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(hil.scooterd_camera PROPERTIES LABELS hil TIMEOUT 60)

add_test(NAME hil.systemd_unit
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_unit_test.sh
                 ${PROJECT_SOURCE_DIR}/systemd/scooterd.service $<TARGET_FILE:scooterd>)
set_tests_properties(hil.systemd_unit PROPERTIES LABELS hil TIMEOUT 60 SKIP_RETURN_CODE 77)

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
# Hardware-in-the-loop style tests: separate processes talking over the mock buses.

# The control socket end to end: scooter-canbus + scooterd (config/hil.toml) driven by
# scooterctl and raw requests, with the test program as the ECU.
add_executable(control_hil_test control_hil_test.cpp)
scooter_target_defaults(control_hil_test)
target_link_libraries(control_hil_test PRIVATE scooter::drivers nlohmann_json::nlohmann_json)
add_dependencies(control_hil_test scooterd scooterctl scooter-canbus)
add_test(NAME ControlHil.ScooterctlAndBadRequestsAgainstARunningScooterd
         COMMAND control_hil_test $<TARGET_FILE:scooterd> $<TARGET_FILE:scooterctl>
                 $<TARGET_FILE:scooter-canbus> ${PROJECT_SOURCE_DIR}/config/hil.toml)
set_tests_properties(ControlHil.ScooterctlAndBadRequestsAgainstARunningScooterd
                     PROPERTIES LABELS "hil" TIMEOUT 300)

# scooter-sim --serve in real time: this program as the daemon on the mock bus (DRIVE_COMMANDs,
# bad frames, the ECU's 100 ms timeout, the shm ring), scooter-sim with a broker of its own,
# and scooterd driving the simulated scooter until it is killed.
add_executable(serve_hil_test serve_hil_test.cpp)
scooter_target_defaults(serve_hil_test)
target_link_libraries(serve_hil_test PRIVATE scooter::drivers nlohmann_json::nlohmann_json)
add_dependencies(serve_hil_test scooter-sim scooter-canbus scooterd)
foreach(test IN ITEMS "drive:ItDrivesOnDriveCommandsIgnoresBadFramesAndBrakesAfterTheTimeout"
                      "own-broker:ItStartsABrokerWhenNoneListensAndRemovesItsSocket"
                      "scooterd:ScooterdTeleopDrivesItAndKillingScooterdBrakesIt"
                      "teach-map:ScooterdWithTheShmCameraTeachesSavesAndLoadsAMapForRepeat")
  string(REPLACE ":" ";" parts "${test}")
  list(GET parts 0 mode)
  list(GET parts 1 name)
  add_test(NAME ServeHil.${name}
           COMMAND serve_hil_test ${mode} $<TARGET_FILE:scooter-canbus> $<TARGET_FILE:scooter-sim>
                   $<TARGET_FILE:scooterd> ${PROJECT_SOURCE_DIR})
  set_tests_properties(ServeHil.${name} PROPERTIES LABELS hil TIMEOUT 120 SKIP_RETURN_CODE 77)
endforeach()

add_test(NAME ServeHil.BadCanCameraAndOptionsAreUsageErrors
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/serve_usage_test.sh $<TARGET_FILE:scooter-sim>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(ServeHil.BadCanCameraAndOptionsAreUsageErrors PROPERTIES LABELS hil TIMEOUT 60)

# Failsafes end to end: a rogue client flooding the bus, the e-stop on the mock GPIO, the
# broker killed and restarted (tests/hil/hil_support.hpp has the shared pieces).
add_executable(failsafe_hil_test failsafe_hil_test.cpp)
scooter_target_defaults(failsafe_hil_test)
target_link_libraries(failsafe_hil_test PRIVATE scooter::drivers nlohmann_json::nlohmann_json)
add_dependencies(failsafe_hil_test scooterd scooter-canbus)
add_test(NAME FailsafeHil.FloodEstopAndBrokerLossAgainstARunningScooterd
         COMMAND failsafe_hil_test $<TARGET_FILE:scooterd> $<TARGET_FILE:scooter-canbus>
                 ${PROJECT_SOURCE_DIR}/config/hil.toml)
set_tests_properties(FailsafeHil.FloodEstopAndBrokerLossAgainstARunningScooterd
                     PROPERTIES LABELS "hil" TIMEOUT 300)

# The memory budget of the whole daemon (issue 8 item 8): scooterd's peak RSS from `stats`
# at 640x480 with a 100k-point map, taught and repeated against scooter-sim --serve.
add_executable(memory_budget_hil_test memory_budget_hil_test.cpp)
scooter_target_defaults(memory_budget_hil_test)
target_link_libraries(memory_budget_hil_test PRIVATE scooter::drivers scooter::estimation
                      scooter::rt nlohmann_json::nlohmann_json)
add_dependencies(memory_budget_hil_test scooter-sim scooter-canbus scooterd)
add_test(NAME MemoryBudgetHil.ScooterdPeakRssWithA100kPointMapAt640x480
         COMMAND memory_budget_hil_test $<TARGET_FILE:scooter-canbus> $<TARGET_FILE:scooter-sim>
                 $<TARGET_FILE:scooterd> ${PROJECT_SOURCE_DIR})
set_tests_properties(MemoryBudgetHil.ScooterdPeakRssWithA100kPointMapAt640x480
                     PROPERTIES LABELS hil TIMEOUT 400 SKIP_RETURN_CODE 77)
