# Security suite: the loop with DDS Security on; intruders without certificate, with a
# foreign CA's certificate and without grants (exit 77 = skipped: no openssl / plugins).
find_package(tinyxml2 QUIET)
if(NOT tinyxml2_FOUND)
  return()  # deploy/CMakeLists.txt warns: libtinyxml2-dev is missing
endif()
add_executable(safescad-intruder intruder.cpp)
target_link_libraries(safescad-intruder PRIVATE safescad_common)

add_executable(test_security test_security.cpp)
target_link_libraries(test_security PRIVATE safescad_deploy_test_rig GTest::gtest)
add_dependencies(test_security safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-table
                 safescad-dds-config safescad-intruder)
add_test(NAME security COMMAND test_security)
set_tests_properties(security PROPERTIES LABELS security SKIP_RETURN_CODE 77 TIMEOUT 150)

