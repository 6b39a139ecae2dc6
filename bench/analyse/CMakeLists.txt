# dnn analyser latency: float and int8 forward pass, region lookup, whole assess() (prints numbers).
add_executable(bench_dnn bench_dnn.cpp)
target_link_libraries(bench_dnn PRIVATE safescad_analyse)
