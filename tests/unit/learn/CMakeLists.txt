# Unit tests of the design-time learning tools (tiny models: the whole run takes seconds).
safescad_add_unit_test(learn_unit_tests SOURCES test_learn.cpp test_baseline.cpp LIBS safescad_learn)
# The shipped model and regions (deploy/models) are attacked in one test.
target_compile_definitions(learn_unit_tests PRIVATE SAFESCAD_DEPLOY_DIR="${SAFESCAD_SOURCE_DIR}/deploy")
# The command line is tested through the real binary.
add_dependencies(learn_unit_tests safescad-learn)
target_compile_definitions(learn_unit_tests PRIVATE SAFESCAD_LEARN_BIN="$<TARGET_FILE:safescad-learn>")
