# Test support shared by the multi-process suites (one build of each, not one per test):
#   safescad_test_harness      the loop harness: stages on a private domain over loopback
#                              (through the one loop launcher) and an observer of the topics;
#   safescad_deploy_test_rig   the deployment rig: stages optionally in network namespaces
#                              (multihost and security suites).
add_library(safescad_test_harness STATIC loop_harness.cpp)
target_include_directories(safescad_test_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(safescad_test_harness PUBLIC safescad_common safescad_launcher GTest::gtest)
target_compile_definitions(safescad_test_harness PUBLIC SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")

add_library(safescad_deploy_test_rig STATIC rig.cpp)
target_include_directories(safescad_deploy_test_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(safescad_deploy_test_rig PUBLIC safescad_common safescad_launcher)
target_compile_definitions(safescad_deploy_test_rig PUBLIC SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                                                          SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
