# What one cycle of the V4L2 camera costs (dequeue, pair, convert, re-queue) per format at
# 640x480, against the peers it should be close to: a plain memcpy of the same pixels, a
# naive YUYV loop, cv::imdecode into a fresh image.
add_executable(v4l2_camera_bench v4l2_camera_bench.cpp)
scooter_target_defaults(v4l2_camera_bench)
target_link_libraries(v4l2_camera_bench PRIVATE v4l2_fake opencv_imgcodecs)
