# monitor: the first MAPE stage. safescad_monitor holds the plain-value logic (sensor
# sources, the driver/signal/vehicle models, CSV format, journey accounting, config) so it
# is unit-testable without DDS and reusable by a training-data generator; the executable
# only wires it to DDS.
add_library(safescad_monitor STATIC
  src/sample.cpp src/vehicle.cpp src/journey.cpp src/driver_process.cpp src/driver_model.cpp
  src/csv.cpp src/sim_source.cpp src/replay_source.cpp src/config.cpp)
target_include_directories(safescad_monitor PUBLIC include)
target_link_libraries(safescad_monitor PUBLIC safescad_common spdlog::spdlog nlohmann_json::nlohmann_json)

# The camera source (OpenCV + dlib) in its own library, so the core above and everything
# that links it (analyse's trainers, validate) need neither. Debian 12 ships OpenCV without
# its CMake package unless the full libopencv-dev is installed: find the five modules here.
find_path(SAFESCAD_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
set(SAFESCAD_OPENCV_LIBS)
foreach(m core imgproc objdetect videoio calib3d)
  find_library(SAFESCAD_OPENCV_${m} opencv_${m} REQUIRED)
  list(APPEND SAFESCAD_OPENCV_LIBS ${SAFESCAD_OPENCV_${m}})
endforeach()
find_package(dlib REQUIRED)
add_library(safescad_monitor_camera STATIC src/eye_state.cpp src/face.cpp src/camera_source.cpp)
target_include_directories(safescad_monitor_camera PUBLIC include)
# SYSTEM: OpenCV 4.6 headers trip -Wdeprecated-enum-enum-conversion under C++20.
target_include_directories(safescad_monitor_camera SYSTEM PUBLIC ${SAFESCAD_OPENCV_INCLUDE})
target_link_libraries(safescad_monitor_camera PUBLIC safescad_monitor ${SAFESCAD_OPENCV_LIBS} PRIVATE dlib::dlib)

add_executable(safescad-monitor src/main.cpp)
target_link_libraries(safescad-monitor PRIVATE safescad_monitor safescad_monitor_camera)
