cmake_minimum_required(VERSION 3.16)
project(mrfdct_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

# The ROS 2 PyPI wheels export targets whose include paths name their own build machine
# (/opt/python/...); CMake rejects a missing path, so `make setup` turns this option on to
# drop such paths at the end of configure. A stock Jazzy install leaves it OFF (no-op).
option(MRFDCT_PRUNE_MISSING_INCLUDE_DIRS "Drop non-existent include dirs of imported targets" OFF)
if(MRFDCT_PRUNE_MISSING_INCLUDE_DIRS)
  function(mrfdct_prune_missing_include_dirs)
    get_directory_property(_targets IMPORTED_TARGETS)
    foreach(_target IN LISTS _targets)
      get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
      if(_dirs)
        set(_kept "")
        foreach(_dir IN LISTS _dirs)
          if(EXISTS "${_dir}" OR _dir MATCHES "^\\$<")
            list(APPEND _kept "${_dir}")
          endif()
        endforeach()
        set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
      endif()
    endforeach()
  endfunction()
  cmake_language(DEFER CALL mrfdct_prune_missing_include_dirs)
endif()

# Python nodes use the C type support only; the C++ generators were half of this build
# (123 of 251 CPU-s in its ninja log). `make setup` turns this on; a stock build, OFF, makes
# the C++ interfaces too.
option(MRFDCT_SKIP_CPP_INTERFACES "Generate the C and Python interfaces only" OFF)
if(MRFDCT_SKIP_CPP_INTERFACES)
  list(FILTER AMENT_EXTENSIONS_rosidl_generate_idl_interfaces EXCLUDE REGEX "_cpp:")
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BenchMeasurement.msg"
  "msg/ClutchCurrents.msg"
  "msg/ControllerState.msg"
  "msg/GearState.msg"
  "msg/ModelFit.msg"
  "msg/PlantTruth.msg"
  "msg/ShiftResult.msg"
  "msg/StateSpaceModel.msg"
  "msg/TorqueReference.msg"
  "srv/StartCapture.srv"
  "srv/StartScenario.srv"
  "srv/StopCapture.srv"
  "action/Identify.action"
  "action/Shift.action"
  DEPENDENCIES builtin_interfaces std_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
