# Unit tests of the analyse stage (plain values, no DDS).
safescad_add_unit_test(analyse_unit_tests
  SOURCES test_features.cpp test_analysers.cpp test_pipeline.cpp test_config.cpp test_dnn.cpp test_baseline.cpp
  LIBS safescad_analyse safescad_learn safescad_learn_synthetic)
target_compile_definitions(analyse_unit_tests PRIVATE SAFESCAD_ANALYSE_TOML="${SAFESCAD_SOURCE_DIR}/deploy/config/analyse.toml")
