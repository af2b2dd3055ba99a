# scooter-vision: the stereo stage on one pair of image files, for checking cameras and
# for regression (issue 5, item 7).
scooter_add_executable(scooter-vision SOURCES scooter_vision.cpp
  DEPS scooter::estimation opencv_imgcodecs CLI11::CLI11 INSTALL)
# scooter-calibrate: stereo calibration from chessboard image pairs, written as the file the
# daemon reads (issue 5, items 1 and 7). rt for the atomic replacement of the output.
scooter_add_executable(scooter-calibrate SOURCES scooter_calibrate.cpp
  DEPS scooter::estimation scooter::rt opencv_imgcodecs CLI11::CLI11 INSTALL)
