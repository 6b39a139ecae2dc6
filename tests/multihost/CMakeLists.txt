# Multi-host suite: stages in separate network namespaces (root only; exit 77 = skipped).
# The rig is shared with the security suite.
find_package(tinyxml2 QUIET)
if(NOT tinyxml2_FOUND)
  return()  # deploy/CMakeLists.txt warns: libtinyxml2-dev is missing
endif()

add_executable(test_multihost test_multihost.cpp)
target_link_libraries(test_multihost PRIVATE safescad_deploy_test_rig GTest::gtest)
add_dependencies(test_multihost safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-dds-config)
add_test(NAME multihost COMMAND test_multihost)
set_tests_properties(multihost PROPERTIES LABELS multihost SKIP_RETURN_CODE 77 TIMEOUT 150 RUN_SERIAL TRUE)

