scooter_add_gtest(app_mode_machine_test SOURCES mode_machine_test.cpp LIBS scooter::app)
scooter_add_gtest(app_daemon_test SOURCES daemon_test.cpp LIBS scooter::app)
scooter_add_gtest(app_daemon_allocation_test
  SOURCES daemon_allocation_test.cpp
  LIBS scooter::app scooter_alloc_guard)
