cmake_minimum_required(VERSION 3.16)
project(tstbi_msgs)

# The ROS 2 Jazzy wheels install their ament tree (share/, include/, lib/) into the prefix of
# the Python environment that builds us: the venv itself, or pip's isolated build overlay.
# Find it from rosidl_adapter (<prefix>/lib/pythonX.Y/site-packages/rosidl_adapter/__init__.py).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c
    "import pathlib, rosidl_adapter; print(pathlib.Path(rosidl_adapter.__file__).resolve().parents[4])"
  OUTPUT_VARIABLE ROS_WHEELS_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _prefix_rc)
if(NOT _prefix_rc EQUAL 0)
  message(FATAL_ERROR "tstbi_msgs: cannot import rosidl_adapter from ${Python3_EXECUTABLE}; "
                      "install the ros-jazzy-* build requirements first")
endif()
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
  OUTPUT_VARIABLE NUMPY_INCLUDE_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
set(ENV{AMENT_PREFIX_PATH} "${ROS_WHEELS_PREFIX}")
list(PREPEND CMAKE_PREFIX_PATH "${ROS_WHEELS_PREFIX}")
message(STATUS "tstbi_msgs: ROS wheels prefix ${ROS_WHEELS_PREFIX}")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GroundMotion.msg"
  "msg/TrainState.msg"
  "msg/TrainResponse.msg"
  "msg/SafetyIndex.msg"
  "msg/SafetyIndices.msg"
  "msg/SpeedAdvisory.msg"
  "msg/EarthquakeAlert.msg"
  "msg/ReplayProgress.msg"
  "msg/TrainStatus.msg"
  "msg/LineStatus.msg"
  "srv/GetAdvisory.srv"
  "srv/AcknowledgeStop.srv"
  DEPENDENCIES builtin_interfaces std_msgs
)

# The wheels' exported *__rosidl_generator_py targets name include directories of the box the
# wheels were built in (/opt/python/...). Point them at this interpreter's headers instead.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_incs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_incs)
    set(_fixed "")
    set(_changed FALSE)
    foreach(_inc IN LISTS _incs)
      if(_inc MATCHES "^/opt/python/")
        set(_changed TRUE)
        if(_inc MATCHES "numpy")
          list(APPEND _fixed "${NUMPY_INCLUDE_DIR}")
        else()
          list(APPEND _fixed "${Python3_INCLUDE_DIRS}")
        endif()
      else()
        list(APPEND _fixed "${_inc}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
