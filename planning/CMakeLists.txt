add_subdirectory(gaze)
