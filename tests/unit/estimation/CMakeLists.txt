# Unit tests of the teach-side estimation: motion model, odometry, map, viewpoints,
# range-profile localization, map file.
scooter_add_gtest(estimation_motion_model_test SOURCES motion_model_test.cpp
                  LIBS scooter::estimation)
scooter_add_gtest(estimation_object_map_test SOURCES object_map_test.cpp
                  LIBS scooter::estimation)
scooter_add_gtest(estimation_range_profile_localizer_test SOURCES range_profile_localizer_test.cpp
                  LIBS scooter::estimation)
scooter_add_gtest(estimation_map_file_test SOURCES map_file_test.cpp
                  LIBS scooter::estimation scooter::rt)
scooter_add_gtest(estimation_teach_loop_test SOURCES teach_loop_test.cpp
                  LIBS scooter::estimation)
