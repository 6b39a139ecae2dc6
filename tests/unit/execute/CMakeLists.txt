safescad_add_unit_test(test_execute SOURCES test_executor.cpp LIBS safescad_execute)
target_compile_definitions(test_execute PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
