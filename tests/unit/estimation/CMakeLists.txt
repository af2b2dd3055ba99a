# Unit tests of the estimation layer. Stereo: exact ray-cast synthetic pairs (stereo_scene.hpp).
scooter_add_gtest(stereo_matcher_test SOURCES stereo_matcher_test.cpp LIBS scooter::estimation)
scooter_add_gtest(stereo_geometry_test SOURCES stereo_geometry_test.cpp LIBS scooter::estimation)
scooter_add_gtest(object_points_test SOURCES object_points_test.cpp LIBS scooter::estimation)
scooter_add_gtest(stereo_pipeline_test SOURCES stereo_pipeline_test.cpp LIBS scooter::estimation)
scooter_add_gtest(stereo_calibration_test SOURCES stereo_calibration_test.cpp LIBS scooter::estimation)
scooter_add_gtest(dense_disparity_test SOURCES dense_disparity_test.cpp LIBS scooter::estimation)
scooter_add_gtest(vertical_segments_test SOURCES vertical_segments_test.cpp
                  LIBS scooter::estimation scooter::config)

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

# Replaces the global operator new to count allocations: not with sanitizers, which own it.
if(NOT SCOOTER_SANITIZE)
  scooter_add_gtest(stereo_alloc_test SOURCES stereo_alloc_test.cpp LIBS scooter::estimation)
  scooter_add_gtest(dense_disparity_alloc_test SOURCES dense_disparity_alloc_test.cpp
                    LIBS scooter::estimation scooter_alloc_guard)
  scooter_add_gtest(vertical_segments_alloc_test SOURCES vertical_segments_alloc_test.cpp
                    LIBS scooter::estimation scooter_alloc_guard)
endif()
scooter_add_gtest(stereo_vision_tool_test SOURCES stereo_vision_tool_test.cpp
                  LIBS scooter::estimation opencv_imgcodecs)
target_compile_definitions(stereo_vision_tool_test
                           PRIVATE SCOOTER_VISION_BIN="$<TARGET_FILE:scooter-vision>")
add_dependencies(stereo_vision_tool_test scooter-vision)
# scooter-calibrate as a separate process on rendered chessboard pairs; its output is also
# fed to scooter-vision --calib.
scooter_add_gtest(stereo_calibrate_tool_test SOURCES stereo_calibrate_tool_test.cpp
                  LIBS scooter::estimation opencv_imgcodecs)
target_compile_definitions(stereo_calibrate_tool_test
                           PRIVATE SCOOTER_CALIBRATE_BIN="$<TARGET_FILE:scooter-calibrate>"
                                   SCOOTER_VISION_BIN="$<TARGET_FILE:scooter-vision>")
add_dependencies(stereo_calibrate_tool_test scooter-calibrate scooter-vision)

scooter_add_gtest(estimation_teach_loop_test SOURCES teach_loop_test.cpp
                  LIBS scooter::estimation)
scooter_add_gtest(vertical_segments_tool_test SOURCES vertical_segments_tool_test.cpp
                  LIBS scooter::estimation opencv_imgcodecs)
target_compile_definitions(vertical_segments_tool_test
                           PRIVATE SCOOTER_VISION_BIN="$<TARGET_FILE:scooter-vision>")
add_dependencies(vertical_segments_tool_test scooter-vision)

# Landmarks on reference planes (issue 9; Moon, Miura, Shirai sec. 2.3-4.2).
scooter_add_gtest(estimation_landmarks_test SOURCES landmarks_test.cpp LIBS scooter::estimation)
scooter_add_gtest(estimation_landmark_localizer_test SOURCES landmark_localizer_test.cpp
                  LIBS scooter::estimation)
if(NOT SCOOTER_SANITIZE)
  scooter_add_gtest(estimation_landmarks_alloc_test SOURCES landmarks_alloc_test.cpp
                    LIBS scooter::estimation scooter_alloc_guard)
  scooter_add_gtest(estimation_landmark_localizer_alloc_test
                    SOURCES landmark_localizer_alloc_test.cpp
                    LIBS scooter::estimation scooter_alloc_guard)
endif()

# The appearance-based visual map (issue 10): attention operator, encoding, tracking, pose.
scooter_add_gtest(estimation_visual_map_test SOURCES visual_map_test.cpp
                  LIBS scooter::estimation)
# Its file (issue 10 item 7): round trip and refusals.
scooter_add_gtest(estimation_visual_map_file_test SOURCES visual_map_file_test.cpp
                  LIBS scooter::estimation)
# Its interpolated form and the pose EKF (issue 10 item 5; Sim and Dudek 003 III-IV).
scooter_add_gtest(estimation_visual_map_filter_test SOURCES visual_map_filter_test.cpp
                  LIBS scooter::estimation)
if(NOT SCOOTER_SANITIZE)
  scooter_add_gtest(estimation_visual_map_filter_alloc_test SOURCES visual_map_filter_alloc_test.cpp
                    LIBS scooter::estimation scooter_alloc_guard)
endif()

# Which fixes the EKF fuses: only from a changed view (estimation/view_change_gate.hpp).
scooter_add_gtest(estimation_view_change_gate_test SOURCES view_change_gate_test.cpp
                  LIBS scooter::estimation)
