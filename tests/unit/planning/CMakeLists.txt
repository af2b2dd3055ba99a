# Unit tests of the planning layer: Dubins and paths, the grid, the planner and its worker,
# the path follower, the exploration policies and the safety bumper.
scooter_add_gtest(planning_path_test SOURCES dubins_path_test.cpp LIBS scooter::planning)
scooter_add_gtest(planning_grid_map_test SOURCES grid_map_test.cpp LIBS scooter::planning)
scooter_add_gtest(planning_planner_test SOURCES planner_test.cpp LIBS scooter::planning)
scooter_add_gtest(planning_worker_test SOURCES planner_worker_test.cpp LIBS scooter::planning
                  LABELS concurrency)
scooter_add_gtest(planning_follower_test SOURCES follower_test.cpp LIBS scooter::planning)
scooter_add_gtest(planning_exploration_test SOURCES exploration_test.cpp LIBS scooter::planning)
scooter_add_gtest(planning_exploration_moves_test SOURCES exploration_moves_test.cpp
                  LIBS scooter::planning)
# Replaces the global operator new to count allocations: not with sanitizers, which own it.
if(NOT SCOOTER_SANITIZE)
  scooter_add_gtest(planning_alloc_test SOURCES alloc_test.cpp
                    LIBS scooter::planning scooter_alloc_guard)
endif()
