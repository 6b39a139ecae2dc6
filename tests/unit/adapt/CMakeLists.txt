# Unit tests of run-time adaptation (docs/adaptation.md).
safescad_add_unit_test(adapt_estimator_test SOURCES estimator_test.cpp LIBS safescad_adapt)
safescad_add_unit_test(adapt_adaptation_test SOURCES adaptation_test.cpp LIBS safescad_adapt
  CLOSED_LOOP Adaptation.MeasuredAdaptiveVsFixedOverJourneys)
safescad_add_unit_test(adapt_process_test SOURCES process_test.cpp LIBS safescad_adapt)
target_compile_definitions(adapt_process_test PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
# The reported level through the in-process loop (validate library) with real analysers.
safescad_add_unit_test(adapt_reported_level_test SOURCES reported_level_test.cpp LIBS safescad_adapt safescad_validate
  CLOSED_LOOP *)
target_compile_definitions(adapt_reported_level_test PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
