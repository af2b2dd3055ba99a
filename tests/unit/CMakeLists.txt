# Unit tests, one folder per layer.
foreach(layer config rt estimation planning gaze sim app)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt)
    add_subdirectory(${layer})
  endif()
endforeach()
