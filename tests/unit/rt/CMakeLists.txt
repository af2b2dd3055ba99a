scooter_add_gtest(rt_log_test SOURCES log_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_overrun_warner_test SOURCES overrun_warner_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_histogram_test SOURCES histogram_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_executive_test SOURCES executive_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_real_clock_test SOURCES real_clock_test.cpp LIBS scooter::rt TIMEOUT 120)
# One label only: scooter_add_gtest hands LABELS to gtest_discover_tests PROPERTIES, where
# a list ("unit;concurrency") is split into separate properties and the label is lost.
scooter_add_gtest(rt_handover_test SOURCES handover_test.cpp LIBS scooter::rt
                  LABELS concurrency)
scooter_add_gtest(rt_sd_notify_test SOURCES sd_notify_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_signals_test SOURCES signals_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_setup_test SOURCES rt_setup_test.cpp LIBS scooter::rt)
scooter_add_gtest(rt_alloc_guard_test SOURCES alloc_guard_test.cpp LIBS scooter_alloc_guard)
# "The loop does not allocate": every stage that joins the loop is added to this test.
scooter_add_gtest(rt_loop_allocation_test SOURCES loop_allocation_test.cpp
                  LIBS scooter::rt scooter_alloc_guard)

scooter_add_gtest(rt_atomic_file_test SOURCES atomic_file_test.cpp LIBS scooter::rt)
