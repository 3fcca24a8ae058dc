# libFuzzer targets (BTRF_FUZZ=ON, clang). `cmake --build DIR --target btrf_fuzz_targets` builds them into
# DIR/fuzz/; scripts/fuzz.sh runs them on fuzz/corpus/<target>/.
set(BTRF_FUZZ_CORE_TARGETS fuzz_model_file fuzz_rgb_model_file fuzz_pose_text fuzz_flat_dataset fuzz_split fuzz_tum fuzz_twelve_scenes
  fuzz_colmap fuzz_nvm fuzz_cambridge)
# Each target links the one module whose readers it fuzzes (and what that module links): the fuzz build compiles
# no more of the core than it runs (not the pipeline, the map or the synthetic scene).
set(_module_fuzz_model_file btrf_forest)
set(_module_fuzz_rgb_model_file btrf_rgb)
foreach(_target ${BTRF_FUZZ_CORE_TARGETS})
  add_executable(${_target} ${_target}.cpp)
  if(DEFINED _module_${_target})
    target_link_libraries(${_target} ${_module_${_target}})
  else()
    target_link_libraries(${_target} btrf_dataset)
  endif()
  target_link_options(${_target} PRIVATE -fsanitize=fuzzer)
endforeach()
# The ROS conversions: src/ros/conversions.cpp compiled in, against the ROS message headers and cv_bridge.
add_executable(fuzz_ros_frame fuzz_ros_frame.cpp ${PROJECT_SOURCE_DIR}/src/ros/conversions.cpp)
# cv_bridge converts the colour encodings and image_geometry reads camera_info (their libraries are not
# instrumented: the fuzzer sees the checks before them).
target_include_directories(fuzz_ros_frame SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(fuzz_ros_frame btrf_geometry ${cv_bridge_LIBRARIES} ${image_geometry_LIBRARIES})
target_link_options(fuzz_ros_frame PRIVATE -fsanitize=fuzzer)
add_custom_target(btrf_fuzz_targets DEPENDS ${BTRF_FUZZ_CORE_TARGETS} fuzz_ros_frame)
set_target_properties(${BTRF_FUZZ_CORE_TARGETS} fuzz_ros_frame PROPERTIES RUNTIME_OUTPUT_DIRECTORY
  ${CMAKE_CURRENT_BINARY_DIR})
