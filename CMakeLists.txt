cmake_minimum_required(VERSION 3.16)
project(btrf_relocalization CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

# Hardening builds (README, Reliability), each in a build folder of its own:
#  BTRF_SANITIZE=address  AddressSanitizer + UndefinedBehaviorSanitizer on every target (gcc: build_asan)
#  BTRF_SANITIZE=thread   ThreadSanitizer on every target (clang with libomp, whose OpenMP barriers TSan
#                         understands through libarcher: build_tsan)
#  BTRF_FUZZ=ON           the libFuzzer targets of fuzz/ (clang; ASan + UBSan): build_fuzz
set(BTRF_SANITIZE "" CACHE STRING "Sanitizers on every target: empty, address (ASan+UBSan) or thread (TSan)")
# CI's ASan stage (run_hardening.sh asan-ci) leaves out UBSan's null and alignment checks: they double gcc's
# compile time of the ASan build (rgbd_relocalizer.cpp: 36.5 s with them, 16.8 s with ASan alone, 2026-12-21). A
# null dereference still stops ASan (SEGV report); the fuzz stage runs clang's full UBSan over the file parsers.
set(BTRF_UBSAN_SKIP "" CACHE STRING "UBSan checks left out of BTRF_SANITIZE=address (e.g. alignment,null)")
option(BTRF_FUZZ "Build the libFuzzer targets of fuzz/ (needs clang)" OFF)
if(BTRF_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g1)
  if(NOT BTRF_UBSAN_SKIP STREQUAL "")
    add_compile_options(-fno-sanitize=${BTRF_UBSAN_SKIP})
  endif()
  add_link_options(-fsanitize=address,undefined)
elseif(BTRF_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=thread)
elseif(NOT BTRF_SANITIZE STREQUAL "")
  message(FATAL_ERROR "BTRF_SANITIZE must be empty, address or thread (got '${BTRF_SANITIZE}')")
endif()
if(BTRF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "BTRF_FUZZ needs clang: CXX=clang++ cmake -DBTRF_FUZZ=ON ...")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=address,undefined)
endif()

# Debian's python3 carries the ROS modules; a pyenv python3 on PATH does not.
foreach(_py PYTHON_EXECUTABLE Python3_EXECUTABLE)
  if(NOT DEFINED ${_py} AND EXISTS /usr/bin/python3)
    set(${_py} /usr/bin/python3 CACHE FILEPATH "Debian python3 with the ROS modules")
  endif()
endforeach()

# BTRF_WITH_ROS=OFF: the core modules and the non-ROS tools (and their unit tests) without catkin or any ROS
# package: the prerequisite of a ROS 2 wrapper. Default ON (the catkin package).
option(BTRF_WITH_ROS "Build the ROS 1 wrapper (nodelet, node, messages, bag tools, rostests)" ON)

find_package(Eigen3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d flann calib3d)
find_package(OpenMP REQUIRED)
# PCL (Debian libpcl-dev): the map cloud (btrf_map: voxel filter, PCD files) and its ROS conversion. Debian's
# pcl_io carries VTK in its link interface, and VTK's VTK::mpi needs the MPI::MPI_C target: find MPI (C) first.
enable_language(C)
find_package(MPI COMPONENTS C REQUIRED)
find_package(PCL REQUIRED COMPONENTS common io filters kdtree search features)
# nanoflann (Debian libnanoflann-dev, header only): the map refinement's nearest map points.
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)

# ROS packages of the wrapper only (btrf_ros, relocalizer_node); the core never uses catkin_INCLUDE_DIRS or
# catkin_LIBRARIES.
set(BTRF_CORE_MODULES btrf_geometry btrf_io btrf_forest btrf_ransac btrf_dataset btrf_rgb btrf_pipeline btrf_map
    btrf_learning)
if(BTRF_WITH_ROS)
  set(BTRF_ROS_DEPENDS roscpp nodelet pluginlib message_filters image_transport cv_bridge image_geometry tf2 tf2_ros tf2_msgs
      diagnostic_updater diagnostic_msgs std_msgs std_srvs geometry_msgs sensor_msgs dynamic_reconfigure)
  find_package(catkin REQUIRED COMPONENTS ${BTRF_ROS_DEPENDS} message_generation)
  add_message_files(DIRECTORY msg FILES RelocalizationResult.msg)
  add_service_files(DIRECTORY srv FILES Relocalize.srv LoadModel.srv SaveModel.srv)
  generate_messages(DEPENDENCIES std_msgs geometry_msgs)
  # cfg/Relocalizer.cfg -> btrf_relocalization/RelocalizerConfig.h (the runtime knobs of the nodelet).
  generate_dynamic_reconfigure_options(cfg/Relocalizer.cfg)
  # source build/devel/setup.bash puts the tools on PATH (scripts/env-hooks).
  catkin_add_env_hooks(50.btrf_relocalization_tools SHELLS sh DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/scripts/env-hooks)
  catkin_package(
    INCLUDE_DIRS include
    LIBRARIES ${BTRF_CORE_MODULES} btrf_ros
    CATKIN_DEPENDS message_runtime ${BTRF_ROS_DEPENDS}
    # What the exported headers include and the libraries link beyond catkin packages (OpenMP: a flag, no paths).
    DEPENDS EIGEN3 OpenCV PCL
  )
  set(BTRF_TOOL_DIR ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION})
  set(BTRF_LIB_DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
  set(BTRF_BIN_DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  set(BTRF_INCLUDE_DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
else()
  set(BTRF_TOOL_DIR ${CMAKE_CURRENT_BINARY_DIR}/bin)
  set(BTRF_LIB_DESTINATION lib)
  set(BTRF_BIN_DESTINATION bin)
  set(BTRF_INCLUDE_DESTINATION include)
  option(CATKIN_ENABLE_TESTING "Build the unit tests" ON)
endif()

# ---------------------------------------------------------------- core modules (no ROS)
# One library per folder of src/, each with its PUBLIC dependencies declared: in a normal build every module is
# a shared library linked with --no-undefined, so a module that uses one it does not declare ("ransac never
# uses the forest") fails to link. The synthetic scene is a module of its own that the ROS wrapper never links.
set(BTRF_NO_UNDEFINED "")
if(BTRF_SANITIZE STREQUAL "" AND NOT BTRF_FUZZ)
  set(BTRF_NO_UNDEFINED "-Wl,--no-undefined")
endif()
function(btrf_module name folder)
  file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${folder}/*.cpp)
  add_library(${name} ${_sources})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:include>)
  target_link_libraries(${name} PUBLIC ${ARGN})
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  target_link_options(${name} PRIVATE ${BTRF_NO_UNDEFINED})
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()
btrf_module(btrf_geometry geometry Eigen3::Eigen opencv_core opencv_imgproc)
btrf_module(btrf_io io)
btrf_module(btrf_forest forest btrf_geometry btrf_io opencv_imgproc OpenMP::OpenMP_CXX)
btrf_module(btrf_ransac ransac btrf_geometry opencv_calib3d OpenMP::OpenMP_CXX)
btrf_module(btrf_dataset dataset btrf_geometry opencv_imgcodecs opencv_imgproc OpenMP::OpenMP_CXX)
btrf_module(btrf_rgb rgb btrf_forest btrf_dataset btrf_ransac opencv_features2d opencv_flann OpenMP::OpenMP_CXX)
btrf_module(btrf_map map btrf_geometry ${PCL_COMMON_LIBRARIES} ${PCL_IO_LIBRARIES} ${PCL_FILTERS_LIBRARIES}
            ${PCL_KDTREE_LIBRARIES} ${PCL_SEARCH_LIBRARIES} ${PCL_FEATURES_LIBRARIES} OpenMP::OpenMP_CXX)
target_include_directories(btrf_map SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_include_directories(btrf_map SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR})
btrf_module(btrf_pipeline pipeline btrf_forest btrf_rgb btrf_ransac btrf_map)
# Making models: the one recipe and builder (btrf_train and live learning), the live learner, the model slot.
btrf_module(btrf_learning learning btrf_pipeline btrf_dataset)
btrf_module(btrf_synthetic synthetic btrf_dataset btrf_rgb)
# Everything of the core, for the tools and tests.
add_library(btrf_core INTERFACE)
target_link_libraries(btrf_core INTERFACE ${BTRF_CORE_MODULES})

# ---------------------------------------------------------------- command-line tools (no ROS)
file(GLOB BTRF_TOOL_SOURCES CONFIGURE_DEPENDS tools/btrf_*.cpp)
add_library(btrf_tool_common STATIC tools/common/cli.cpp tools/common/option_flags.cpp tools/common/plot.cpp
            tools/common/report.cpp)
target_link_libraries(btrf_tool_common PUBLIC btrf_core)
target_include_directories(btrf_tool_common PUBLIC tools)
set(BTRF_TOOLS "")
foreach(_src ${BTRF_TOOL_SOURCES})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(${_name} ${_src})
  target_link_libraries(${_name} btrf_tool_common)
  set_target_properties(${_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  list(APPEND BTRF_TOOLS ${_name})
endforeach()
target_link_libraries(btrf_make_synthetic btrf_synthetic)

install(TARGETS ${BTRF_CORE_MODULES} btrf_synthetic ${BTRF_TOOLS}
  ARCHIVE DESTINATION ${BTRF_LIB_DESTINATION}
  LIBRARY DESTINATION ${BTRF_LIB_DESTINATION}
  RUNTIME DESTINATION ${BTRF_BIN_DESTINATION})
install(DIRECTORY include/btrf/ DESTINATION ${BTRF_INCLUDE_DESTINATION}/btrf)

if(BTRF_WITH_ROS)
  # -------------------------------------------------------------- ROS wrapper (src/ros, include/btrf/ros)
  file(GLOB BTRF_ROS_SOURCES CONFIGURE_DEPENDS src/ros/*.cpp)
  list(REMOVE_ITEM BTRF_ROS_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/ros/relocalizer_node.cpp)
  add_library(btrf_ros ${BTRF_ROS_SOURCES})
  # Never in a unity build (the sanitizer stages of CI build the rest as one, docs/reliability.md): namespace btrf::ros
  # beside ::ros in one translation unit makes the generated dynamic_reconfigure header's ros:: ambiguous.
  set_target_properties(btrf_ros PROPERTIES UNITY_BUILD OFF)
  target_include_directories(btrf_ros PUBLIC
    $<BUILD_INTERFACE:${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_INCLUDE_DESTINATION}>)
  target_include_directories(btrf_ros SYSTEM PUBLIC ${catkin_INCLUDE_DIRS})
  # pcl_conversions (Debian libpcl-conversions-dev, header-only): ~map_cloud (src/ros/map_publisher.cpp).
  find_package(pcl_conversions REQUIRED)
  target_include_directories(btrf_ros SYSTEM PRIVATE ${pcl_conversions_INCLUDE_DIRS})
  target_link_libraries(btrf_ros PUBLIC btrf_learning btrf_pipeline btrf_map ${catkin_LIBRARIES})
  target_compile_options(btrf_ros PRIVATE -Wall -Wextra)
  add_dependencies(btrf_ros ${PROJECT_NAME}_generate_messages_cpp ${catkin_EXPORTED_TARGETS})
  add_dependencies(btrf_ros ${PROJECT_NAME}_gencfg)

  # The core stays ROS-free: fail the configure if anything makes a core module link a ROS library.
  foreach(_module ${BTRF_CORE_MODULES} btrf_synthetic)
    get_target_property(_links ${_module} LINK_LIBRARIES)
    foreach(_lib ${catkin_LIBRARIES})
      if(_lib IN_LIST _links)
        message(FATAL_ERROR "${_module} must not link ROS (${_lib}); ROS code belongs in btrf_ros")
      endif()
    endforeach()
  endforeach()

  add_executable(relocalizer_node src/ros/relocalizer_node.cpp)
  target_link_libraries(relocalizer_node btrf_ros)
  set_target_properties(relocalizer_node PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})

  # ------------------------------------------------------------ rosbag tools (tools/ros)
  # btrf_dataset_to_bag writes a dataset into a bag; btrf_evaluate_bag evaluates the relocalizer on a replay.
  find_package(rosbag REQUIRED)
  find_package(tf2_msgs REQUIRED)
  # btrf_bag_reader: training frames and tf lookups from any recording (tools/ros/bag_reader.h), for
  # btrf_bag_to_dataset, btrf_evaluate_bag and btrf_train --bag.
  add_library(btrf_bag_reader STATIC tools/ros/bag_reader.cpp)
  target_include_directories(btrf_bag_reader SYSTEM PUBLIC ${rosbag_INCLUDE_DIRS} ${tf2_msgs_INCLUDE_DIRS})
  target_include_directories(btrf_bag_reader PUBLIC tools)
  target_link_libraries(btrf_bag_reader PUBLIC btrf_ros btrf_tool_common ${rosbag_LIBRARIES})
  target_compile_options(btrf_bag_reader PRIVATE -Wall -Wextra)
  set_target_properties(btrf_bag_reader PROPERTIES POSITION_INDEPENDENT_CODE ON)
  set(BTRF_BAG_TOOLS btrf_dataset_to_bag btrf_evaluate_bag btrf_bag_to_dataset)
  foreach(_tool ${BTRF_BAG_TOOLS})
    add_executable(${_tool} tools/ros/${_tool}.cpp)
    target_link_libraries(${_tool} btrf_bag_reader)
    target_compile_options(${_tool} PRIVATE -Wall -Wextra)
    set_target_properties(${_tool} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  endforeach()
  # btrf_train --bag.
  target_link_libraries(btrf_train btrf_bag_reader)
  target_compile_definitions(btrf_train PRIVATE BTRF_HAVE_BAG=1)

  install(TARGETS btrf_ros relocalizer_node ${BTRF_BAG_TOOLS}
    ARCHIVE DESTINATION ${BTRF_LIB_DESTINATION}
    LIBRARY DESTINATION ${BTRF_LIB_DESTINATION}
    RUNTIME DESTINATION ${BTRF_BIN_DESTINATION})
  # evaluate_bag.launch's player (a script: in the devel space roslaunch finds it in the package's source folder)
  install(PROGRAMS tools/ros/play_when_ready DESTINATION ${BTRF_BIN_DESTINATION})
  install(DIRECTORY launch config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
endif()

# ---------------------------------------------------------------- fuzz targets (fuzz/, BTRF_FUZZ)
if(BTRF_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---------------------------------------------------------------- tests
# Test executables and fixture models are built by the `tests` target, never by `all` (catkin's convention:
# `catkin_make`, `catkin build` and `catkin_make install` build none of them; `catkin_make run_tests`,
# `catkin test` and `cmake --build DIR --target tests` do). scripts/build.sh builds both.
function(btrf_test_targets)
  if(NOT TARGET tests)
    add_custom_target(tests)
  endif()
  foreach(_t ${ARGN})
    set_target_properties(${_t} PROPERTIES EXCLUDE_FROM_ALL TRUE)
    add_dependencies(tests ${_t})
  endforeach()
endfunction()
if(CATKIN_ENABLE_TESTING)
  find_package(GTest REQUIRED)
  if(NOT TARGET GTest::gtest)
    message(FATAL_ERROR "GoogleTest not found: run scripts/install_deps.sh")
  endif()
  include(GoogleTest)
  get_filename_component(BTRF_SHARED_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../shared/data ABSOLUTE)
  file(GLOB BTRF_UNIT_TEST_SOURCES CONFIGURE_DEPENDS test/unit/*.cpp)
  # CI's sanitizer stages build btrf_unit_tests from the files of the tests they run only (compile time):
  # BTRF_UNIT_TESTS_ONLY keeps the files named (test/unit/NAME.cpp), BTRF_UNIT_TESTS_EXCLUDE drops them.
  set(BTRF_UNIT_TESTS_ONLY "" CACHE STRING "Build btrf_unit_tests from these test/unit files only (names, no .cpp)")
  set(BTRF_UNIT_TESTS_EXCLUDE "" CACHE STRING "Build btrf_unit_tests without these test/unit files (names, no .cpp)")
  foreach(_names BTRF_UNIT_TESTS_ONLY BTRF_UNIT_TESTS_EXCLUDE)
    foreach(_name ${${_names}})
      if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/${_name}.cpp)
        message(FATAL_ERROR "${_names}: no test/unit/${_name}.cpp")
      endif()
    endforeach()
  endforeach()
  if(NOT BTRF_UNIT_TESTS_ONLY STREQUAL "")
    set(BTRF_UNIT_TEST_SOURCES "")
    foreach(_name ${BTRF_UNIT_TESTS_ONLY})
      list(APPEND BTRF_UNIT_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/${_name}.cpp)
    endforeach()
  endif()
  foreach(_name ${BTRF_UNIT_TESTS_EXCLUDE})
    list(REMOVE_ITEM BTRF_UNIT_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/${_name}.cpp)
  endforeach()
  add_executable(btrf_unit_tests ${BTRF_UNIT_TEST_SOURCES})
  target_link_libraries(btrf_unit_tests btrf_core btrf_synthetic GTest::gtest_main)
  set_target_properties(btrf_unit_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  target_compile_definitions(btrf_unit_tests PRIVATE
    BTRF_SHARED_DATA_DIR="${BTRF_SHARED_DATA_DIR}"
    BTRF_TOOL_DIR="${BTRF_TOOL_DIR}"
    BTRF_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  # The Tools.* and SyntheticTool.* tests run the command-line tools; CI's sanitizer stages leave those tests out
  # and build only the targets they run (BTRF_UNIT_TESTS_BUILD_TOOLS=OFF).
  option(BTRF_UNIT_TESTS_BUILD_TOOLS "btrf_unit_tests depends on the command-line tools its tool tests run" ON)
  if(BTRF_UNIT_TESTS_BUILD_TOOLS)
    add_dependencies(btrf_unit_tests ${BTRF_TOOLS})
  endif()
  gtest_discover_tests(btrf_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  btrf_test_targets(btrf_unit_tests)
endif()

if(CATKIN_ENABLE_TESTING AND BTRF_WITH_ROS)

  # -------------------------------------------------------------- ROS wrapper tests (test/ros)
  # Without a master: conversions, covariance, latest-frame hand-over, statistics; and the live learner's tests
  # (test/unit, run by ctest from btrf_unit_tests), so that CI's ASan stage, which runs this binary whole, runs
  # the learner's training and map threads too.
  add_executable(btrf_ros_unit_tests test/ros/test_ros_units.cpp test/ros/test_reconfigure_defaults.cpp
                 test/unit/test_live_learner.cpp)
  target_link_libraries(btrf_ros_unit_tests btrf_ros btrf_synthetic GTest::gtest_main)
  set_target_properties(btrf_ros_unit_tests PROPERTIES UNITY_BUILD OFF)  # as btrf_ros
  gtest_discover_tests(btrf_ros_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120 TEST_FILTER "-LiveLearner.*")

  # rostests. Fixture: a small model trained at build time by the package's own tools on the synthetic scene
  # (the test node renders the same scene with btrf::SyntheticScene).
  find_package(rostest REQUIRED)
  # Sanitizer builds: the nodelet is loaded into Debian's (uninstrumented) nodelet manager, so the ASan runtime
  # must be preloaded into the processes that rostest starts; the Python of roslaunch/rostest leaks by design
  # (interpreter arenas), so leak detection is off there (the unit tests keep it).
  set(BTRF_ROSTEST_SANITIZER_ENV "")
  # ~max_frame_age of the rostests that call ~relocalize on "the last frame": the default (0.5 s) in normal
  # builds; sanitizer builds process a frame in more than that on a busy machine, so they get 3 s.
  set(BTRF_ROSTEST_MAX_FRAME_AGE 0.5)
  if(NOT BTRF_SANITIZE STREQUAL "")
    set(BTRF_ROSTEST_MAX_FRAME_AGE 3.0)
  endif()
  if(BTRF_SANITIZE STREQUAL "address")
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE _asan_runtime
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
    set(BTRF_ROSTEST_SANITIZER_ENV "LD_PRELOAD=${_asan_runtime};ASAN_OPTIONS=detect_leaks=0")
  endif()
  # BTRF_TEST_FIXTURE_DIR: the test_fixture folder of another build of this source (CI's sanitizer builds use
  # build/test_fixture, made by scripts/run_tests.sh) instead of training the fixture models and writing the bag
  # here: the rostests then use those files, and the build runs none of its own tools.
  set(BTRF_TEST_FIXTURE_DIR "" CACHE PATH
      "Use the fixture models and bag of another build's test_fixture folder instead of making them here")
  if(BTRF_TEST_FIXTURE_DIR STREQUAL "")
    set(BTRF_ROS_FIXTURE_DIR ${CMAKE_CURRENT_BINARY_DIR}/test_fixture)
  else()
    get_filename_component(BTRF_ROS_FIXTURE_DIR ${BTRF_TEST_FIXTURE_DIR} ABSOLUTE)
  endif()
  set(BTRF_ROS_FIXTURE_MODEL ${BTRF_ROS_FIXTURE_DIR}/synthetic_320x240.btrf)
  set(BTRF_ROS_FIXTURE_RGB_MODEL ${BTRF_ROS_FIXTURE_DIR}/synthetic_320x240_rgb.btrf)
  set(BTRF_BAG_FIXTURE ${BTRF_ROS_FIXTURE_DIR}/scene_test_5hz.bag)
  set(BTRF_BAG_BASELINE_JSON ${BTRF_ROS_FIXTURE_DIR}/scene_test_btrf_evaluate.json)
  if(NOT BTRF_TEST_FIXTURE_DIR STREQUAL "")
    foreach(_f ${BTRF_ROS_FIXTURE_MODEL} ${BTRF_ROS_FIXTURE_RGB_MODEL} ${BTRF_BAG_FIXTURE} ${BTRF_BAG_BASELINE_JSON})
      if(NOT EXISTS ${_f})
        message(FATAL_ERROR "BTRF_TEST_FIXTURE_DIR: ${_f} does not exist (build btrf_bag_test_fixture there first)")
      endif()
    endforeach()
    add_custom_target(btrf_ros_test_fixture)
  else()
    add_custom_command(OUTPUT ${BTRF_ROS_FIXTURE_MODEL}
      COMMAND btrf_make_synthetic --out ${BTRF_ROS_FIXTURE_DIR}/scene --frames 60 --width 320 --height 240
              --block 10 --force
      COMMAND btrf_train --dataset ${BTRF_ROS_FIXTURE_DIR}/scene --split ${BTRF_ROS_FIXTURE_DIR}/scene/train.txt
              --out ${BTRF_ROS_FIXTURE_MODEL} --trees 3 --pixels 1500 --force --quiet
      DEPENDS btrf_make_synthetic btrf_train
      COMMENT "Training the rostest fixture model on the synthetic scene"
      VERBATIM)
    # The RGB-only model of the same scene (btrf_train --mode rgb: labels from the depth, no depth at test time).
    add_custom_command(OUTPUT ${BTRF_ROS_FIXTURE_RGB_MODEL}
      COMMAND btrf_train --mode rgb --dataset ${BTRF_ROS_FIXTURE_DIR}/scene
              --split ${BTRF_ROS_FIXTURE_DIR}/scene/train.txt --out ${BTRF_ROS_FIXTURE_RGB_MODEL} --trees 3 --dims 32
              --force --quiet
      DEPENDS btrf_train ${BTRF_ROS_FIXTURE_MODEL}
      COMMENT "Training the RGB-only rostest fixture model on the synthetic scene"
      VERBATIM)
    add_custom_target(btrf_ros_test_fixture DEPENDS ${BTRF_ROS_FIXTURE_MODEL} ${BTRF_ROS_FIXTURE_RGB_MODEL})
  endif()

  add_executable(test_relocalizer_ros test/ros/test_relocalizer_ros.cpp)
  target_link_libraries(test_relocalizer_ros btrf_ros btrf_synthetic GTest::gtest)
  set_target_properties(test_relocalizer_ros PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  add_dependencies(test_relocalizer_ros btrf_ros_test_fixture relocalizer_node)
  # slam_drift.test: a test node of its own plays a SLAM stack (odom -> camera with a growing drift).
  add_executable(test_slam_drift test/ros/test_slam_drift.cpp)
  target_link_libraries(test_slam_drift btrf_ros btrf_synthetic GTest::gtest)
  set_target_properties(test_slam_drift PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  add_dependencies(test_slam_drift btrf_ros_test_fixture relocalizer_node)
  # Soak harness (scripts/soak.sh, test/soak/soak.launch): not a ctest test; CI runs a 30 s soak.
  add_executable(btrf_soak_harness test/soak/soak_harness.cpp)
  target_include_directories(btrf_soak_harness PRIVATE test/ros)
  target_include_directories(btrf_soak_harness SYSTEM PRIVATE ${tf2_msgs_INCLUDE_DIRS})
  target_link_libraries(btrf_soak_harness btrf_ros btrf_synthetic)
  set_target_properties(btrf_soak_harness PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  add_dependencies(btrf_soak_harness btrf_ros_test_fixture relocalizer_node)
  # rosbag tools: btrf_dataset_to_bag and btrf_evaluate_bag (offline) without a master.
  add_executable(btrf_bag_tools_tests test/ros/test_bag_tools.cpp)
  target_include_directories(btrf_bag_tools_tests SYSTEM PRIVATE ${rosbag_INCLUDE_DIRS} ${tf2_msgs_INCLUDE_DIRS})
  target_link_libraries(btrf_bag_tools_tests btrf_ros btrf_bag_reader btrf_synthetic ${rosbag_LIBRARIES}
                        GTest::gtest_main)
  target_compile_definitions(btrf_bag_tools_tests PRIVATE BTRF_TOOL_DIR="${BTRF_TOOL_DIR}"
                             BTRF_SHARED_DATA_DIR="${BTRF_SHARED_DATA_DIR}")
  add_dependencies(btrf_bag_tools_tests ${BTRF_BAG_TOOLS})
  gtest_discover_tests(btrf_bag_tools_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

  # No COST on the long tests: started first (2026-12-20), catkin_workspace's compiler ran beside the CPU-bound
  # documented_commands and bag_training, and ctest took 750 s against 651 s in definition order, where the long
  # tests end the run beside the rostests, which mostly wait.
  # bag_training: a driver + SLAM recording of the shared redkitchen frames written by a writer of the test's own
  # (test/ros/slam_bag_writer.cpp: SLAM poses on /tf off the image stamps, tracking lost over the test.txt
  # blocks); btrf_train --bag against btrf_train --dataset on the same frames, both measured on test.txt.
  add_executable(slam_bag_writer test/ros/slam_bag_writer.cpp)
  target_link_libraries(slam_bag_writer btrf_bag_reader)
  set_target_properties(slam_bag_writer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  add_test(NAME bag_training
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/bag_training.sh ${BTRF_TOOL_DIR}
                   ${BTRF_SHARED_DATA_DIR}/7scenes-redkitchen ${CMAKE_CURRENT_BINARY_DIR}/test/bag_training)
  set_tests_properties(bag_training PROPERTIES TIMEOUT 900)
  # learn_bag: docs/learning.md's `evaluate_bag.launch learn:=true` on such a recording (SLAM poses over the
  # train.txt blocks only, in time order): no model, the node learns while SLAM tracks and relocalizes the rest.
  add_test(NAME learn_bag
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/learn_bag.sh ${BTRF_TOOL_DIR}
                   ${BTRF_SHARED_DATA_DIR}/7scenes-redkitchen ${CMAKE_CURRENT_BINARY_DIR}/test/learn_bag)
  set_tests_properties(learn_bag PROPERTIES TIMEOUT 600)

  # evaluate_bag.test: the fixture scene's test frames (blocks 10-19, 30-39, 50-59: 30 frames) as a 5 Hz bag,
  # replayed through launch/evaluate_bag.launch, against btrf_evaluate on the same frames (both made here).
  set(BTRF_BAG_FRAMES 30)
  set(BTRF_BAG_RESULT_DIR ${CMAKE_CURRENT_BINARY_DIR}/test/ros)
  set(BTRF_BAG_RESULT_JSON ${BTRF_BAG_RESULT_DIR}/evaluate_bag_result.json)
  if(NOT BTRF_TEST_FIXTURE_DIR STREQUAL "")
    add_custom_target(btrf_bag_test_fixture)
  else()
    add_custom_command(OUTPUT ${BTRF_BAG_FIXTURE} ${BTRF_BAG_BASELINE_JSON}
      COMMAND btrf_dataset_to_bag --dataset ${BTRF_ROS_FIXTURE_DIR}/scene --split ${BTRF_ROS_FIXTURE_DIR}/scene/test.txt
              --out ${BTRF_BAG_FIXTURE} --rate 5 --force
      COMMAND btrf_evaluate --model ${BTRF_ROS_FIXTURE_MODEL} --dataset ${BTRF_ROS_FIXTURE_DIR}/scene
              --split ${BTRF_ROS_FIXTURE_DIR}/scene/test.txt --json ${BTRF_BAG_BASELINE_JSON} --quiet
      # Not the model file itself (that would run its command here too): what retrains it, retriggers this.
      DEPENDS btrf_dataset_to_bag btrf_evaluate btrf_make_synthetic btrf_train
      COMMENT "Writing the bag of the rostest fixture scene and its btrf_evaluate baseline"
      VERBATIM)
    add_custom_target(btrf_bag_test_fixture DEPENDS ${BTRF_BAG_FIXTURE} ${BTRF_BAG_BASELINE_JSON})
  endif()
  add_dependencies(btrf_bag_test_fixture btrf_ros_test_fixture)
  add_executable(test_evaluate_bag test/ros/test_evaluate_bag.cpp)
  target_link_libraries(test_evaluate_bag GTest::gtest_main)
  target_compile_definitions(test_evaluate_bag PRIVATE BTRF_BAG_RESULT_JSON="${BTRF_BAG_RESULT_JSON}"
    BTRF_BAG_BASELINE_JSON="${BTRF_BAG_BASELINE_JSON}" BTRF_BAG_FRAMES=${BTRF_BAG_FRAMES})
  set_target_properties(test_evaluate_bag PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${BTRF_TOOL_DIR})
  add_dependencies(test_evaluate_bag btrf_bag_test_fixture btrf_evaluate_bag btrf_ros)
  # btrf_evaluate_bag --live with no relocalizer, with no result while the bag plays, with no bag: exits 1 with
  # the cause, never hangs (test/ros/evaluate_bag_failures.sh).
  add_test(NAME evaluate_bag_failures
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/evaluate_bag_failures.sh ${BTRF_TOOL_DIR}
                   ${BTRF_BAG_FIXTURE} ${CMAKE_CURRENT_BINARY_DIR}/test/evaluate_bag_failures)
  set_tests_properties(evaluate_bag_failures PROPERTIES TIMEOUT 180)
  # relocalizer.launch on its defaults (tf on) keeps a 30 Hz replay's rate as with tf off: without odometry, with
  # odom_frame:=none and beside a simulated odometry (test/ros/tf_rate.sh; the fixture scene's 60 frames).
  add_test(NAME tf_rate
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/tf_rate.sh ${BTRF_TOOL_DIR} ${BTRF_ROS_FIXTURE_MODEL}
                   ${BTRF_ROS_FIXTURE_DIR}/scene ${CMAKE_CURRENT_BINARY_DIR}/test/tf_rate 30 all)
  set_tests_properties(tf_rate PROPERTIES TIMEOUT 300)

  # Every command block of README.md and docs/*.md runs as written (roslaunch, rosservice call, rostopic pub,
  # rosbag record, rosrun, the tools), against the fixture model and a driver + SLAM recording of the fixture
  # scene (test/docs/documented_commands.sh).
  add_test(NAME documented_commands
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/docs/documented_commands.sh ${CMAKE_CURRENT_BINARY_DIR}
                   ${BTRF_ROS_FIXTURE_MODEL} ${BTRF_TOOL_DIR} ${BTRF_ROS_FIXTURE_DIR}/scene
                   ${BTRF_SHARED_DATA_DIR}/7scenes-redkitchen)
  set_tests_properties(documented_commands PROPERTIES TIMEOUT 900)
  # The package in a catkin workspace: catkin_make (no test built), catkin_make install and the tools run from the
  # install space with rosrun, catkin build (catkin-tools) and a gtest suite through catkin's run_tests, each
  # from a clean clone of the source's HEAD, in a folder of TMPDIR (inside the source tree roslaunch would find
  # the clones' launch files too) (test/ros/catkin_workspace.sh).
  add_test(NAME catkin_workspace
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/catkin_workspace.sh ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(catkin_workspace PROPERTIES TIMEOUT 1500)
  # relocalizer.launch's driver presets and arguments as roslaunch resolves them (test/ros/launch_presets.sh).
  add_test(NAME launch_presets COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/ros/launch_presets.sh
                                       ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(launch_presets PROPERTIES TIMEOUT 120)

  btrf_test_targets(btrf_ros_unit_tests test_relocalizer_ros test_slam_drift btrf_soak_harness btrf_bag_tools_tests
                    slam_bag_writer test_evaluate_bag btrf_ros_test_fixture btrf_bag_test_fixture)

  # What CI's sanitizer stages run (scripts/run_hardening.sh asan-ci, tsan-ci), as one goal: `cmake --build
  # --target a b c` builds a, b and c one after the other (the top-level Makefile is .NOTPARALLEL), this in parallel.
  add_custom_target(btrf_sanitizer_ci_targets)
  add_dependencies(btrf_sanitizer_ci_targets btrf_unit_tests btrf_ros_unit_tests test_relocalizer_ros relocalizer_node
                   btrf_ros)
  # The same less btrf_unit_tests (CI's asan-ci with ASAN_CI_UNIT=0: the nodelet and its rostests only).
  add_custom_target(btrf_sanitizer_ros_targets)
  add_dependencies(btrf_sanitizer_ros_targets btrf_ros_unit_tests test_relocalizer_ros relocalizer_node btrf_ros)

  foreach(_test continuous on_demand bad_input no_model odom base_frame max_rate reconfigure evaluate_bag slam_drift
          rgb_only learn learn_on_demand)
    configure_file(test/ros/${_test}.test.in ${CMAKE_CURRENT_BINARY_DIR}/test/ros/${_test}.test @ONLY)
    set(_file ${CMAKE_CURRENT_BINARY_DIR}/test/ros/${_test}.test)
    add_rostest(${_file} DEPENDENCIES test_relocalizer_ros test_slam_drift)
    # add_rostest names the test after the file path less the source and the binary folder prefixes, in an
    # order that depends on the release (Debian 12: source first, 13: binary first), so the name depends on
    # where the build folder is: derive it both ways and take the one that exists.
    foreach(_order "${PROJECT_SOURCE_DIR}/;${PROJECT_BINARY_DIR}/" "${PROJECT_BINARY_DIR}/;${PROJECT_SOURCE_DIR}/")
      set(_name ${_file})
      foreach(_prefix ${_order})
        string(FIND "${_name}" "${_prefix}" _at)
        if(_at EQUAL 0)
          string(LENGTH "${_prefix}" _len)
          string(SUBSTRING "${_name}" ${_len} -1 _name)
        endif()
      endforeach()
      string(REPLACE "/" "_" _name "${_name}")
      if(TEST _ctest_${PROJECT_NAME}_rostest_${_name})
        break()
      endif()
    endforeach()
    # ROS_HOSTNAME=localhost: the test master and nodes never resolve the machine's hostname (containers and CI
    # runners often have one that is not in /etc/hosts: roslaunch then died in getaddrinfo).
    set(_env "ROS_HOME=${CMAKE_CURRENT_BINARY_DIR}/ros_home" "ROS_HOSTNAME=localhost"
        ${BTRF_ROSTEST_SANITIZER_ENV})
    set_tests_properties(_ctest_${PROJECT_NAME}_rostest_${_name} PROPERTIES TIMEOUT 300 ENVIRONMENT "${_env}")
  endforeach()

  # catkin's run_tests (`catkin_make run_tests`, `catkin test`) runs the gtest suites too, each writing its xunit
  # file for catkin_test_results, as catkin_run_tests_target() does for the rostests, but without its ctest test
  # (ctest runs these suites test by test: gtest_discover_tests above).
  foreach(_suite btrf_unit_tests btrf_ros_unit_tests btrf_bag_tools_tests)
    set(_results ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/gtest-${_suite}.xml)
    # One argument, as catkin_add_gtest() passes it: run_tests.py runs it through the shell.
    set(_cmd ${CATKIN_ENV} ${PYTHON_EXECUTABLE} ${catkin_EXTRAS_DIR}/test/run_tests.py ${_results}
             "$<TARGET_FILE:${_suite}> --gtest_output=xml:${_results}")
    add_custom_target(run_tests_${PROJECT_NAME}_gtest_${_suite} COMMAND ${_cmd} VERBATIM)
    add_dependencies(run_tests_${PROJECT_NAME}_gtest_${_suite} ${_suite})
    add_dependencies(run_tests_${PROJECT_NAME} run_tests_${PROJECT_NAME}_gtest_${_suite})
    add_custom_target(_run_tests_${PROJECT_NAME}_gtest_${_suite} COMMAND ${_cmd} VERBATIM)
    add_dependencies(_run_tests_${PROJECT_NAME}_gtest_${_suite} clean_test_results_${PROJECT_NAME} tests ${_suite})
    add_dependencies(_run_tests_${PROJECT_NAME} _run_tests_${PROJECT_NAME}_gtest_${_suite})
  endforeach()
endif()
