# Issue 4: swap analysers (oracle -> dnn) on a running loop without restarting the planner.
# Included from tests/integration/CMakeLists.txt.
add_executable(test_analyser_swap ${CMAKE_CURRENT_LIST_DIR}/test_analyser_swap.cpp)
target_link_libraries(test_analyser_swap PRIVATE safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_analyser_swap PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(test_analyser_swap safescad-monitor safescad-analyse safescad-plan safescad-execute)
gtest_discover_tests(test_analyser_swap PROPERTIES LABELS integration TIMEOUT 120 DISCOVERY_TIMEOUT 30)
