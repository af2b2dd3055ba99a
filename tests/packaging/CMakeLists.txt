# Packaging test (issue 8 item 5): cmake --install into a DESTDIR puts every file in its FHS
# place and keeps an existing config; where dpkg-deb exists, the .deb CPack builds is
# inspected (contents, dependencies, conffiles, maintainer scripts). Nothing is installed
# on this machine.
set(programs scooterd scooter-canbus scooter-cameras)
if(TARGET scooter-sim)
  list(APPEND programs scooter-sim)
endif()
string(REPLACE ";" "," programs "${programs}")
add_test(NAME packaging.install_and_deb
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR} ${programs})
set_tests_properties(packaging.install_and_deb PROPERTIES LABELS packaging TIMEOUT 300
                     SKIP_RETURN_CODE 77)
