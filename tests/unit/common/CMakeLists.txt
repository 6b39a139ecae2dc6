safescad_add_unit_test(test_common
  SOURCES test_controller_table.cpp test_qos.cpp test_config.cpp test_markup.cpp test_stats.cpp test_clock.cpp test_take_counted.cpp
          test_heap_trimmer.cpp test_stage_loop.cpp
  LIBS safescad_common)
target_compile_definitions(test_common PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
# Table signatures and trust (openssl generates the test keys) and the Cyclone DDS
# configuration checker: unit tests of common, no stage processes.
safescad_add_unit_test(test_table_signature SOURCES test_table_signature.cpp test_table_trust.cpp LIBS safescad_common)
safescad_add_unit_test(test_dds_config SOURCES test_dds_config.cpp LIBS safescad_common)
target_compile_definitions(test_dds_config PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
# The project's thread pool (safescad_core only, so it builds without DDS).
safescad_add_unit_test(test_thread_pool SOURCES test_thread_pool.cpp LIBS safescad_core Threads::Threads)
