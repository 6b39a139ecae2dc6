safescad_add_unit_test(test_common
  SOURCES test_controller_table.cpp test_qos.cpp test_config.cpp test_stats.cpp test_clock.cpp
  LIBS safescad_common)
target_compile_definitions(test_common PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
