# Unit tests of the synthesiser (spec, design space, evaluation, search, export).
safescad_add_unit_test(synth_spec_test SOURCES spec_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_design_space_test SOURCES design_space_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_evaluate_test SOURCES evaluate_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_search_test SOURCES search_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_export_test SOURCES export_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_commands_test SOURCES commands_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_perception_test SOURCES perception_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_mrm_test SOURCES mrm_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_complete_test SOURCES complete_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_population_test SOURCES population_test.cpp LIBS safescad_synth)
safescad_add_unit_test(synth_plot_ticks_test SOURCES plot_ticks_test.cpp LIBS safescad_synth)
# The evaluator's own -O0 copy (see the test's header): the target_clones kernels called
# out-of-line helpers with the wrong vector ABI there.
safescad_add_unit_test(synth_evaluate_o0_test SOURCES evaluate_o0_test.cpp ${SAFESCAD_SOURCE_DIR}/synth/src/evaluate.cpp
                       ${SAFESCAD_SOURCE_DIR}/synth/src/dobrushin_kernels.cpp LIBS safescad_synth)
target_compile_options(synth_evaluate_o0_test PRIVATE -O0)
