cmake_minimum_required(VERSION 3.16)
project(biobiped_rt C)

set(CMAKE_C_STANDARD 11)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(ament_cmake REQUIRED)
find_package(rcl REQUIRED)
find_package(rcutils REQUIRED)
find_package(rosidl_runtime_c REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(rosgraph_msgs REQUIRED)
find_package(biobiped_msgs REQUIRED)

# A plain shared library, loaded with ctypes by biobiped_control.compiled_loop (no Python headers).
add_library(biobiped_rt SHARED src/controller_loop.c)
target_include_directories(biobiped_rt PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_compile_options(biobiped_rt PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-format-truncation)
# only what the loop calls is needed at run time (rcl's exported targets also name Fast DDS and its XML parser)
target_link_options(biobiped_rt PRIVATE -Wl,--as-needed)
target_link_libraries(biobiped_rt PUBLIC
  rcl::rcl rcutils::rcutils rosidl_runtime_c::rosidl_runtime_c
  sensor_msgs::sensor_msgs__rosidl_generator_c sensor_msgs::sensor_msgs__rosidl_typesupport_c
  rosgraph_msgs::rosgraph_msgs__rosidl_generator_c rosgraph_msgs::rosgraph_msgs__rosidl_typesupport_c
  biobiped_msgs::biobiped_msgs__rosidl_generator_c biobiped_msgs::biobiped_msgs__rosidl_typesupport_c)

# found where it was linked from (the venv's ROS libraries, biobiped_msgs' install)
set_target_properties(biobiped_rt PROPERTIES INSTALL_RPATH_USE_LINK_PATH TRUE)

install(TARGETS biobiped_rt LIBRARY DESTINATION lib)
install(DIRECTORY include/ DESTINATION include)
ament_package()
