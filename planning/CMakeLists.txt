# planning: pure computation on numbers (no OS or driver headers): the planning grid with
# its inflation and distance transform, paths of lines and arcs, Dubins paths, the
# Hybrid-A* planner and its worker thread, the Stanley path follower (issue 7 items 1-3), the
# exploration policies and the safety bumper (issue 10 item 6).
# The worker uses the header-only hand-over buffers of rt/ (no link to scooter_rt).
scooter_add_library(planning
  SOURCES
    path.cpp
    dubins.cpp
    grid_map.cpp
    planner.cpp
    planner_worker.cpp
    follower.cpp
    exploration.cpp
    exploration_moves.cpp
  DEPS
    scooter::estimation Eigen3::Eigen Threads::Threads)

add_subdirectory(gaze)
