scooter_add_gtest(rt_log_test SOURCES log_test.cpp LIBS scooter::rt)
