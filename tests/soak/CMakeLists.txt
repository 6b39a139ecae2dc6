# The soak (issue 15): four stages plus adapt over real DDS for a long simulated journey,
# with hourly table swaps, an analyser restart and a lossy stretch (test_soak.cpp says what
# passes). Two CTest entries run the one binary:
#   soak_short  2 simulated hours at 100x (about 75 s), label soak-short: in CI;
#   soak_day    24 simulated hours at 100x (about 15 min), label soak: not in CI;
#               scripts/soak.sh runs it, with the stages built under ASan+UBSan.
add_executable(test_soak test_soak.cpp)
target_link_libraries(test_soak PRIVATE safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_soak PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
add_dependencies(test_soak safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-adapt)
add_test(NAME soak_short COMMAND test_soak)
set_tests_properties(soak_short PROPERTIES LABELS soak-short TIMEOUT 600 ENVIRONMENT
                                           "SAFESCAD_SOAK_HOURS=2;SAFESCAD_SOAK_TIME_SCALE=100")
add_test(NAME soak_day COMMAND test_soak)
set_tests_properties(soak_day PROPERTIES LABELS soak TIMEOUT 7200 ENVIRONMENT
                                         "SAFESCAD_SOAK_HOURS=24;SAFESCAD_SOAK_TIME_SCALE=100")
