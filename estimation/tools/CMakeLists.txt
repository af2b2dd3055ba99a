# scooter-vision: the stereo stage on one pair of image files, for checking cameras and
# for regression (issue 5, item 7).
scooter_add_executable(scooter-vision SOURCES scooter_vision.cpp
  DEPS scooter::estimation opencv_imgcodecs CLI11::CLI11 INSTALL)
