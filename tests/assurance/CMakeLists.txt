# Assurance: the loop keeps the synthesiser's promise (docs/validation.md). Label: assurance.
# test_validation: oracle prediction inside the measured intervals (in-process), DDS mode
# and in-process mode agree, an imperfect analyser's confusion matrix and objective shift,
# the rules detection-lag perception model inside the rules journeys, the oracle prediction
# inside for the two shipped front controllers (deploy/controllers/front-*.json).
add_executable(test_validation test_validation.cpp)
target_link_libraries(test_validation PRIVATE safescad_validate safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_validation PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                                                  SAFESCAD_DEPLOY_DIR="${SAFESCAD_SOURCE_DIR}/deploy")
add_dependencies(test_validation safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-validate)
gtest_discover_tests(test_validation PROPERTIES LABELS assurance TIMEOUT 240 DISCOVERY_TIMEOUT 30)

# test_validation_mrm: the MRM-aware design space (docs/synthesis.md) predicts the loop as
# shipped (oracle, default controller, take-over window 15 s with its minimum-risk manoeuvres).
add_executable(test_validation_mrm test_validation_mrm.cpp)
target_link_libraries(test_validation_mrm PRIVATE safescad_validate safescad_common GTest::gtest_main)
gtest_discover_tests(test_validation_mrm PROPERTIES LABELS assurance TIMEOUT 120 DISCOVERY_TIMEOUT 30)

# test_validation_step: the rules analyser's stepwise perception model
# (deploy/spec/rules-step-perception.json, fitted by safescad-analyse-eval --on-change step)
# inside the rules journeys of the front controllers; the tool's step output loadable with
# the rates it printed.
add_executable(test_validation_step test_validation_step.cpp)
target_link_libraries(test_validation_step PRIVATE safescad_validate safescad_common GTest::gtest_main)
target_compile_definitions(test_validation_step PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                                                       SAFESCAD_DEPLOY_DIR="${SAFESCAD_SOURCE_DIR}/deploy")
add_dependencies(test_validation_step safescad-analyse-eval)
gtest_discover_tests(test_validation_step PROPERTIES LABELS assurance TIMEOUT 120 DISCOVERY_TIMEOUT 30)

# The command line: bad values get a clear error, the JSON and SVG outputs are written.
set(_v $<TARGET_FILE:safescad-validate>)
add_test(NAME validate_cli_bad_journeys COMMAND ${_v} --journeys 0)
set_tests_properties(validate_cli_bad_journeys PROPERTIES LABELS assurance WILL_FAIL TRUE)
add_test(NAME validate_cli_bad_analyser COMMAND ${_v} --journeys 2 --journey 60 --analyser nosuch)
set_tests_properties(validate_cli_bad_analyser PROPERTIES LABELS assurance
  PASS_REGULAR_EXPRESSION "safescad-validate: .*nosuch")
add_test(NAME validate_cli_bad_planning_rate COMMAND ${_v} --journeys 2 --journey 60 --planning-rate fast)
set_tests_properties(validate_cli_bad_planning_rate PROPERTIES LABELS assurance
  PASS_REGULAR_EXPRESSION "--planning-rate 'fast' is not spec, loop or a rate")
add_test(NAME validate_cli_dds_takeover_window COMMAND ${_v} --mode dds --journeys 2 --journey 60 --takeover-window 14400)
set_tests_properties(validate_cli_dds_takeover_window PROPERTIES LABELS assurance
  PASS_REGULAR_EXPRESSION "--takeover-window 14400: the dds mode's execute stage accepts at most 600 s")
add_test(NAME validate_cli_outputs
  COMMAND ${CMAKE_COMMAND} -DVALIDATE=${_v} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/cli-out
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_outputs.cmake)
set_tests_properties(validate_cli_outputs PROPERTIES LABELS assurance TIMEOUT 60)
add_test(NAME validate_cli_per_driver
  COMMAND ${CMAKE_COMMAND} -DVALIDATE=${_v} -DSYNTH=$<TARGET_FILE:safescad-synth> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/cli-per-driver
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_per_driver.cmake)
set_tests_properties(validate_cli_per_driver PROPERTIES LABELS assurance TIMEOUT 60)
add_test(NAME analyse_eval_perception_model
  COMMAND ${CMAKE_COMMAND} -DEVAL=$<TARGET_FILE:safescad-analyse-eval> -DVALIDATE=${_v}
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/eval-perception -P ${CMAKE_CURRENT_SOURCE_DIR}/analyse_eval_perception.cmake)
set_tests_properties(analyse_eval_perception_model PROPERTIES LABELS assurance TIMEOUT 60)

# safescad-adapt in the loop (docs/adaptation.md): drifting driver served a signed table the
# planner swaps in, matching driver none, RateEstimate content, untrusted key refused,
# restart keeps the counts, bad configuration/state file, safescad-up --adapt. 45-80 s at 1000x
# with ctest -j2 (docs/adaptation.md).
add_executable(test_adapt test_adapt.cpp)
target_link_libraries(test_adapt PRIVATE safescad_synth safescad_test_harness GTest::gtest_main)
target_compile_definitions(test_adapt PRIVATE SAFESCAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(test_adapt safescad-monitor safescad-analyse safescad-plan safescad-execute safescad-adapt safescad-sign
                 safescad-up)
gtest_discover_tests(test_adapt PROPERTIES LABELS assurance TIMEOUT 150 DISCOVERY_TIMEOUT 30)

# test_dnn_tail: the dnn analyser with the per-driver baseline (takeover-v3) meets the tail
# goals of issue 17 on 40 journeys of 4 h (docs/dnn.md, "Serving every driver").
add_executable(test_dnn_tail test_dnn_tail.cpp)
target_link_libraries(test_dnn_tail PRIVATE safescad_validate GTest::gtest_main)
gtest_discover_tests(test_dnn_tail PROPERTIES LABELS assurance TIMEOUT 180 DISCOVERY_TIMEOUT 30)
