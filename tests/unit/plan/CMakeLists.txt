safescad_add_unit_test(test_plan SOURCES test_controller.cpp test_plan_config.cpp LIBS safescad_plan)
target_compile_definitions(test_plan PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
