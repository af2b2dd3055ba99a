# The visual map (issue 10): candidate extraction on rendered 640x480 images beside
# cv::goodFeaturesToTrack on the same images, and one localization against a trained map, in the
# same run (docs/performance.md).
if(TARGET benchmark::benchmark)
  scooter_add_executable(visual_map_bench SOURCES visual_map_bench.cpp
                         DEPS scooter::estimation scooter::sim benchmark::benchmark)
  target_compile_definitions(visual_map_bench PRIVATE SCOOTER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
