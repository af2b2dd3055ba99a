# Scenario tests: the daemon's core in lockstep with the simulated scooter.
scooter_add_gtest(scenario_teach_test SOURCES teach_scenario_test.cpp LIBS scooter::sim_runner
                  LABELS scenario TIMEOUT 600)
# 30 s standing still in TEACH: the view-change gate keeps the estimate and its uncertainty.
scooter_add_gtest(scenario_standstill_test SOURCES standstill_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 600)
scooter_add_gtest(scenario_loop_allocation_test SOURCES loop_allocation_scenario_test.cpp
                  LIBS scooter::sim_runner scooter_alloc_guard LABELS scenario TIMEOUT 600)
scooter_add_gtest(scenario_repeat_test SOURCES repeat_scenario_test.cpp LIBS scooter::sim_runner
                  LABELS scenario TIMEOUT 900)
scooter_add_gtest(scenario_replan_test SOURCES replan_scenario_test.cpp LIBS scooter::sim_runner
                  LABELS scenario TIMEOUT 600)
scooter_add_gtest(scenario_record_replay_test SOURCES record_replay_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 900)
scooter_add_gtest(scenario_relocalize_test SOURCES relocalize_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 900)
# The stereo stage on shipped worlds against their true surfaces (issue 5's accuracy bars).
scooter_add_gtest(scenario_stereo_worlds_test SOURCES stereo_worlds_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 300)
# Landmarks in the loop (issue 9 items 6-7): the changed scene's bar, the report section.
scooter_add_gtest(scenario_landmark_test SOURCES landmark_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 600)
# The visual-map EKF along a path through a trained square (issue 10 item 5).
scooter_add_gtest(scenario_visual_map_filter_test SOURCES visual_map_filter_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 600)
# Exploration with the visual map (issue 10 item 6): the loop, its stop conditions, the report
# section; the command line's --policy.
scooter_add_gtest(scenario_explore_test SOURCES explore_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 600)
add_test(NAME ExploreScenario.BadPolicyIsAUsageErrorNamingTheChoices
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/explore_usage_test.sh $<TARGET_FILE:scooter-sim>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(ExploreScenario.BadPolicyIsAUsageErrorNamingTheChoices
                     PROPERTIES LABELS scenario TIMEOUT 60)
# Global relocalization in the daemon (issue 10 item 7): teach, map save with the visual map,
# a fresh daemon relocalizes by a pan sweep.
scooter_add_gtest(scenario_relocalize_daemon_test SOURCES relocalize_daemon_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 900)
# The EXPLORE mode of the daemon (issue 10 item 6): explore in exploration_room in lockstep,
# its end with a reason, the refusals.
scooter_add_gtest(scenario_explore_daemon_test SOURCES explore_daemon_scenario_test.cpp
                  LIBS scooter::sim_runner LABELS scenario TIMEOUT 900)
