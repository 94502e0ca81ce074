cmake_minimum_required(VERSION 3.16)
project(kohonav_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# --- ROS 2 from PyPI wheels ---------------------------------------------------
# The wheels' exported *__rosidl_generator_py targets name include directories
# of the wheel build farm (/opt/python/cp311-cp311/...), which do not exist
# here. Drop them and use this machine's Python and NumPy headers instead.
# On a normal ROS 2 install no target names such a path and this block does
# nothing. (Listing imported targets needs CMake >= 3.21; the wheels' cmake is 4.x.)
set(_kohonav_imported "")
if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.21)
  get_directory_property(_kohonav_imported IMPORTED_TARGETS)
endif()
set(_kohonav_broken_targets "")
foreach(_target IN LISTS _kohonav_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs AND "${_dirs}" MATCHES "(^|;)/opt/python/")
    list(APPEND _kohonav_broken_targets ${_target})
  endif()
endforeach()
if(_kohonav_broken_targets)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  foreach(_target IN LISTS _kohonav_broken_targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    list(FILTER _dirs EXCLUDE REGEX "^/opt/python/")
    list(APPEND _dirs ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _dirs)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dirs}")
  endforeach()
  message(STATUS "kohonav_msgs: replaced /opt/python/ include directories of: ${_kohonav_broken_targets}")
endif()
# ------------------------------------------------------------------------------

# Only these files are interfaces; the Rust crate next to this file (Cargo.toml,
# src/, tests/, tools/, ros_std/) is not part of the ament build.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SensorReading.msg"
  "msg/Move.msg"
  "msg/Outcome.msg"
  "msg/Beacon.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
