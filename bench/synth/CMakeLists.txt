# Synthesiser benchmarks: a command that prints the numbers docs/synthesis.md reports.
add_executable(synth_bench synth_bench.cpp)
target_link_libraries(synth_bench PRIVATE safescad_synth)
target_compile_options(synth_bench PRIVATE -O3)
