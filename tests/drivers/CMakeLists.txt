# Driver tests: every backend through its seam, with fakes that keep real state.
scooter_add_gtest(gpio_gpiod_test SOURCES gpio_gpiod_test.cpp gpio_fake_chip.cpp
                  LIBS scooter::drivers LABELS drivers)
scooter_add_gtest(gpio_mock_test SOURCES gpio_mock_test.cpp LIBS scooter::drivers LABELS drivers)
scooter_add_gtest(gpio_backend_test SOURCES gpio_backend_test.cpp LIBS scooter::drivers
                  LABELS drivers)
scooter_add_gtest(shm_ring_test SOURCES shm_ring_test.cpp LIBS scooter::drivers LABELS drivers)
# One label only: gtest_discover_tests drops every label after the first of a list.
scooter_add_gtest(shm_concurrency_test SOURCES shm_concurrency_test.cpp LIBS scooter::drivers
                  LABELS concurrency)
scooter_add_gtest(shm_process_test SOURCES shm_process_test.cpp LIBS scooter::drivers
                  LABELS drivers)
scooter_add_gtest(gpio_debounce_test SOURCES gpio_debounce_test.cpp LIBS scooter::drivers
                  LABELS drivers)
