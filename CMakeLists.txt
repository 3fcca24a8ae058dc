cmake_minimum_required(VERSION 3.16)
project(btrf_relocalization CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

# Debian's python3 carries the ROS modules; a pyenv python3 on PATH does not.
foreach(_py PYTHON_EXECUTABLE Python3_EXECUTABLE)
  if(NOT DEFINED ${_py} AND EXISTS /usr/bin/python3)
    set(${_py} /usr/bin/python3 CACHE FILEPATH "Debian python3 with the ROS modules")
  endif()
endforeach()

find_package(catkin REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(OpenMP REQUIRED)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES btrf_core
)

# ---------------------------------------------------------------- core library (no ROS)
file(GLOB_RECURSE BTRF_CORE_SOURCES CONFIGURE_DEPENDS
  src/*.cpp)
list(FILTER BTRF_CORE_SOURCES EXCLUDE REGEX ".*/src/ros/.*")
add_library(btrf_core ${BTRF_CORE_SOURCES})
target_include_directories(btrf_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(btrf_core PUBLIC Eigen3::Eigen ${OpenCV_LIBS} OpenMP::OpenMP_CXX)
target_compile_options(btrf_core PRIVATE -Wall -Wextra)
set_target_properties(btrf_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# ---------------------------------------------------------------- command-line tools (no ROS)
set(BTRF_TOOL_DIR ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION})
file(GLOB BTRF_TOOL_SOURCES CONFIGURE_DEPENDS tools/btrf_*.cpp)
add_library(btrf_tool_common STATIC tools/common/cli.cpp tools/common/plot.cpp)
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

install(TARGETS btrf_core ${BTRF_TOOLS}
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/btrf/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION}/btrf)
install(DIRECTORY launch config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# ---------------------------------------------------------------- tests
if(CATKIN_ENABLE_TESTING)
  find_package(GTest REQUIRED)
  if(NOT TARGET GTest::gtest)
    message(FATAL_ERROR "GoogleTest not found: run scripts/install_deps.sh")
  endif()
  include(GoogleTest)
  get_filename_component(BTRF_SHARED_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../shared/data ABSOLUTE)
  file(GLOB BTRF_UNIT_TEST_SOURCES CONFIGURE_DEPENDS test/unit/*.cpp)
  add_executable(btrf_unit_tests ${BTRF_UNIT_TEST_SOURCES})
  target_link_libraries(btrf_unit_tests btrf_core GTest::gtest_main)
  target_compile_definitions(btrf_unit_tests PRIVATE
    BTRF_SHARED_DATA_DIR="${BTRF_SHARED_DATA_DIR}"
    BTRF_TOOL_DIR="${BTRF_TOOL_DIR}"
    BTRF_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  add_dependencies(btrf_unit_tests ${BTRF_TOOLS})
  gtest_discover_tests(btrf_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()
