# HIL tests: the daemon, the mock CAN bus and the simulator as separate processes.
add_test(NAME hil.scooterd_sigterm
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scooterd_sigterm_test.sh $<TARGET_FILE:scooterd>
                 $<TARGET_FILE:scooter-canbus> ${PROJECT_SOURCE_DIR})
set_tests_properties(hil.scooterd_sigterm PROPERTIES LABELS hil TIMEOUT 60)

add_test(NAME hil.systemd_unit
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_unit_test.sh
                 ${PROJECT_SOURCE_DIR}/systemd/scooterd.service $<TARGET_FILE:scooterd>)
set_tests_properties(hil.systemd_unit PROPERTIES LABELS hil TIMEOUT 60 SKIP_RETURN_CODE 77)
