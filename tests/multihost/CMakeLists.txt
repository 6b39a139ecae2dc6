# Multi-host suite: stages in separate network namespaces (root only; exit 77 = skipped).
# The rig is shared with the security suite.
find_package(tinyxml2 QUIET)
if(NOT tinyxml2_FOUND)
  return()  # deploy/CMakeLists.txt warns: libtinyxml2-dev is missing
endif()
add_library(safescad_deploy_test_rig STATIC rig.cpp)
target_include_directories(safescad_deploy_test_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(safescad_deploy_test_rig PUBLIC safescad_common safescad_launcher)
target_compile_definitions(safescad_deploy_test_rig PUBLIC SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                                                          SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")

add_executable(test_multihost test_multihost.cpp)
target_link_libraries(test_multihost PRIVATE safescad_deploy_test_rig GTest::gtest)
add_dependencies(test_multihost safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-dds-config)
add_test(NAME multihost COMMAND test_multihost)
set_tests_properties(multihost PROPERTIES LABELS multihost SKIP_RETURN_CODE 77 TIMEOUT 150 RUN_SERIAL TRUE)

add_executable(test_dds_config test_dds_config.cpp)
target_link_libraries(test_dds_config PRIVATE safescad_deploy_support GTest::gtest_main)
target_compile_definitions(test_dds_config PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
add_test(NAME multihost_dds_config COMMAND test_dds_config)
set_tests_properties(multihost_dds_config PROPERTIES LABELS multihost TIMEOUT 30)
