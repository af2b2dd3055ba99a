# gaze: observation planning of the repeat phase (Kidono, Miura, Shirai 2002, sec. 3.2):
# observable areas of the map points, the predicted stereo view of a point, gaze selection
# minimizing the predicted localization uncertainty, viewpoints along a path.
scooter_add_library(gaze
  SOURCES
    view_model.cpp
    observable_areas.cpp
    gaze_params.cpp
    gaze_selector.cpp
    viewpoint_planner.cpp
    edge_gaze.cpp
    landmark_rules.cpp
  DEPS
    scooter::estimation)
