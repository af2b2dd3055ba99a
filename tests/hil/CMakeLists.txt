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
