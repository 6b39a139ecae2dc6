# monitor: the first MAPE stage. safescad_monitor holds the plain-value logic (sensor
# sources, the driver/signal/vehicle models, CSV format, journey accounting, config, the
# eye-state rules) so it is unit-testable without DDS and reusable by a training-data
# generator; safescad_monitor_node wires it to DDS.
add_library(safescad_monitor STATIC
  src/sample.cpp src/vehicle.cpp src/journey.cpp src/driver_process.cpp src/driver_model.cpp
  src/csv.cpp src/sim_source.cpp src/replay_source.cpp src/config.cpp src/eye_state.cpp)
target_include_directories(safescad_monitor PUBLIC include)
target_link_libraries(safescad_monitor PUBLIC safescad_dds spdlog::spdlog nlohmann_json::nlohmann_json)

# The camera source (OpenCV + dlib) in its own library, so the core above and everything
# that links it (the trainers, validate) need neither. It is built when OpenCV's modules and
# dlib are installed (scripts/setup.sh --test installs them; the main job, scripts/run.sh,
# does not need them): without them safescad-monitor refuses --source camera by name.
# Debian 12 ships OpenCV without its CMake package unless the full libopencv-dev is
# installed: the five modules are found here.
find_path(SAFESCAD_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4)
set(SAFESCAD_OPENCV_LIBS)
set(_camera_deps ${SAFESCAD_OPENCV_INCLUDE})
foreach(m core imgproc objdetect videoio calib3d)
  find_library(SAFESCAD_OPENCV_${m} opencv_${m})
  list(APPEND SAFESCAD_OPENCV_LIBS ${SAFESCAD_OPENCV_${m}})
  list(APPEND _camera_deps ${SAFESCAD_OPENCV_${m}})
endforeach()
find_package(dlib QUIET)
set(SAFESCAD_CAMERA ON)
foreach(d ${_camera_deps})
  if(NOT d)
    set(SAFESCAD_CAMERA OFF)
  endif()
endforeach()
if(NOT dlib_FOUND)
  set(SAFESCAD_CAMERA OFF)
endif()

# The node (the DDS wiring of the sources, with the camera when it is built) and the
# executable, whose main only runs it.
add_library(safescad_monitor_node STATIC src/node.cpp)
target_link_libraries(safescad_monitor_node PUBLIC safescad_monitor safescad_stage)
add_executable(safescad-monitor src/main.cpp)
target_link_libraries(safescad-monitor PRIVATE safescad_monitor_node)
if(SAFESCAD_CAMERA)
  add_library(safescad_monitor_camera STATIC src/face.cpp src/camera_source.cpp)
  target_include_directories(safescad_monitor_camera PUBLIC include)
  # SYSTEM: OpenCV 4.6 headers trip -Wdeprecated-enum-enum-conversion under C++20.
  target_include_directories(safescad_monitor_camera SYSTEM PUBLIC ${SAFESCAD_OPENCV_INCLUDE})
  target_link_libraries(safescad_monitor_camera PUBLIC safescad_monitor ${SAFESCAD_OPENCV_LIBS} PRIVATE dlib::dlib)
  target_link_libraries(safescad_monitor_node PUBLIC safescad_monitor_camera)
  target_compile_definitions(safescad_monitor_node PRIVATE SAFESCAD_HAVE_CAMERA=1)
else()
  message(STATUS "monitor: OpenCV (core imgproc objdetect videoio calib3d) or dlib not found: safescad-monitor is "
                 "built without the camera source (scripts/setup.sh --test installs them)")
endif()
