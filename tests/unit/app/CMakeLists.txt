scooter_add_gtest(app_mode_machine_test SOURCES mode_machine_test.cpp LIBS scooter::app)
