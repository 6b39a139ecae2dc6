# Fault-injection tests: killed and hung stages, message loss, bad input, blocking writes
# (real processes, real DDS, loopback, private domain per run). Label: fault.
add_executable(test_faults test_faults.cpp test_bad_input.cpp)
target_link_libraries(test_faults PRIVATE safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_faults PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                                               SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
add_dependencies(test_faults safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-up)
gtest_discover_tests(test_faults PROPERTIES LABELS fault TIMEOUT 180 DISCOVERY_TIMEOUT 30)
