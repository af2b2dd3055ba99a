scooter_add_gtest(rt_log_test SOURCES log_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_atomic_file_test SOURCES atomic_file_test.cpp LIBS scooter::rt)
