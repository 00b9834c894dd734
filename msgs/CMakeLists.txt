cmake_minimum_required(VERSION 3.16)
project(rov_thrust_allocator_msgs NONE)

# The generated C/C++ type supports need compilers; enabling them after project()
# keeps the "NONE" above from hiding a missing compiler behind a confusing error.
enable_language(C CXX)

if(NOT CMAKE_C_STANDARD)
  set(CMAKE_C_STANDARD 99)
endif()
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ThrustCommand.msg"
  "msg/AllocationStatus.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
