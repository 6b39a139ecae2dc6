# Unit tests of the monitor stage (no DDS): driver CTMC statistics, script and CSV parsing,
# signal model means, vehicle model, journey accounting, configuration.
safescad_add_unit_test(monitor_unit_tests
  SOURCES test_driver_process.cpp test_driver_model.cpp test_csv.cpp test_sim_source.cpp test_config.cpp
  LIBS safescad_monitor)
target_compile_definitions(monitor_unit_tests PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")

# The eye-state rules (plain values) and the camera source on real faces (issue 12): scenes
# generated at test time from Debian's photos.
safescad_add_unit_test(monitor_eye_state_tests SOURCES test_eye_state.cpp LIBS safescad_monitor)
if(TARGET safescad_camera_scenes)
  safescad_add_unit_test(monitor_camera_tests SOURCES test_camera.cpp LIBS safescad_monitor_camera safescad_camera_scenes)
endif()
