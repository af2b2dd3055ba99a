# Unit tests of gaze selection: observable areas, U(psi), the choice, viewpoints.
scooter_add_gtest(gaze_observable_areas_test SOURCES observable_areas_test.cpp
                  LIBS scooter::gaze)
scooter_add_gtest(gaze_selector_test SOURCES gaze_selector_test.cpp LIBS scooter::gaze)
# Gaze on the attentive boundary edge and the extraction / stop rules (issue 9 item 7).
scooter_add_gtest(gaze_edge_gaze_test SOURCES edge_gaze_test.cpp LIBS scooter::gaze)
scooter_add_gtest(gaze_landmark_rules_test SOURCES landmark_rules_test.cpp LIBS scooter::gaze)
scooter_add_gtest(gaze_viewpoint_planner_test SOURCES viewpoint_planner_test.cpp
                  LIBS scooter::gaze)
# Replaces the global operator new to count allocations: not with sanitizers, which own it.
if(NOT SCOOTER_SANITIZE)
  scooter_add_gtest(gaze_alloc_test SOURCES gaze_alloc_test.cpp
                    LIBS scooter::gaze scooter_alloc_guard)
endif()
scooter_add_gtest(gaze_config_test SOURCES gaze_config_test.cpp LIBS scooter::gaze scooter::config)
