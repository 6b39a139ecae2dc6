# Multi-process tests over real Cyclone DDS on loopback, each run on its own domain id.
add_executable(test_loop test_loop.cpp)
target_link_libraries(test_loop PRIVATE safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_loop PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(test_loop safescad-monitor safescad-analyse safescad-plan safescad-execute)
gtest_discover_tests(test_loop PROPERTIES LABELS integration TIMEOUT 120 DISCOVERY_TIMEOUT 30)
include(analyser_swap.cmake OPTIONAL)

# Start-up grace and clean stop (issue 15): no alert at a normal start, no fault at the end.
add_executable(test_start_stop test_start_stop.cpp)
target_link_libraries(test_start_stop PRIVATE safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_start_stop PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                                                   SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
add_dependencies(test_start_stop safescad-up safescad-monitor safescad-analyse safescad-plan safescad-execute)
gtest_discover_tests(test_start_stop PROPERTIES LABELS integration TIMEOUT 120 DISCOVERY_TIMEOUT 30)

# Signed controller tables end to end (issue 6): the planner with table_public_key.
add_executable(test_signed_tables test_signed_tables.cpp)
target_link_libraries(test_signed_tables PRIVATE safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_signed_tables PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(test_signed_tables safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-table
                 safescad-sign)
gtest_discover_tests(test_signed_tables PROPERTIES LABELS integration TIMEOUT 120 DISCOVERY_TIMEOUT 30)

# The camera path end to end (issue 12): a generated "falling asleep" video through the loop.
if(TARGET safescad_camera_scenes)
  add_executable(test_camera_loop test_camera_loop.cpp)
  target_link_libraries(test_camera_loop PRIVATE safescad_test_harness safescad_camera_scenes GTest::gtest_main)
  add_dependencies(test_camera_loop safescad-monitor safescad-analyse safescad-plan safescad-execute)
  gtest_discover_tests(test_camera_loop PROPERTIES LABELS integration TIMEOUT 120 DISCOVERY_TIMEOUT 30)
endif()
