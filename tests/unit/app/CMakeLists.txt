scooter_add_gtest(app_mode_machine_test SOURCES mode_machine_test.cpp LIBS scooter::app)
scooter_add_gtest(app_pose_trust_test SOURCES pose_trust_test.cpp LIBS scooter::app)
scooter_add_gtest(app_daemon_test SOURCES daemon_test.cpp LIBS scooter::app)
scooter_add_gtest(app_daemon_options_test SOURCES daemon_options_test.cpp LIBS scooter::app)
scooter_add_gtest(app_explore_worker_test SOURCES explore_worker_test.cpp LIBS scooter::app
                  LABELS concurrency)
scooter_add_gtest(app_repeat_plan_test SOURCES repeat_plan_test.cpp LIBS scooter::app)
scooter_add_gtest(app_daemon_allocation_test
  SOURCES daemon_allocation_test.cpp
  LIBS scooter::app scooter_alloc_guard)
scooter_add_gtest(app_control_protocol_test SOURCES control_protocol_test.cpp LIBS scooter::app)
scooter_add_gtest(app_control_server_test SOURCES control_server_test.cpp LIBS scooter::app
                  TIMEOUT 240)
scooter_add_gtest(app_scooterctl_test SOURCES scooterctl_test.cpp LIBS scooter::ctl)
scooter_add_gtest(app_map_store_test SOURCES map_store_test.cpp LIBS scooter::app TIMEOUT 900)
scooter_add_gtest(app_black_box_test SOURCES black_box_test.cpp LIBS scooter::app)
scooter_add_gtest(app_recording_test
  SOURCES recording_test.cpp
  LIBS scooter::app scooter_alloc_guard)
