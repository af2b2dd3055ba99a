# Unit tests of the estimation layer. Stereo: exact ray-cast synthetic pairs (stereo_scene.hpp).
scooter_add_gtest(stereo_matcher_test SOURCES stereo_matcher_test.cpp LIBS scooter::estimation)
scooter_add_gtest(stereo_geometry_test SOURCES stereo_geometry_test.cpp LIBS scooter::estimation)
scooter_add_gtest(stereo_pipeline_test SOURCES stereo_pipeline_test.cpp LIBS scooter::estimation)
scooter_add_gtest(stereo_calibration_test SOURCES stereo_calibration_test.cpp LIBS scooter::estimation)
# Replaces the global operator new to count allocations: not with sanitizers, which own it.
if(NOT SCOOTER_SANITIZE)
  scooter_add_gtest(stereo_alloc_test SOURCES stereo_alloc_test.cpp LIBS scooter::estimation)
endif()
