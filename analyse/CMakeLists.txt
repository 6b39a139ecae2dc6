# analyse: sensor samples -> sliding-window features -> analyser (oracle, rules; dnn later)
# -> Attentiveness. The library is plain values (unit-testable without DDS); main.cpp wires
# it to DDS. See docs/analyse.md.
add_library(safescad_analyse STATIC
  src/features.cpp src/analyser.cpp src/oracle.cpp src/rules.cpp src/pipeline.cpp)
target_include_directories(safescad_analyse PUBLIC include)
target_link_libraries(safescad_analyse PUBLIC safescad_common)

# Synthetic driver signals for tests and the evaluation tool (not used by the stage itself).
add_library(safescad_analyse_synthetic STATIC src/synthetic.cpp)
target_include_directories(safescad_analyse_synthetic PUBLIC include)
target_link_libraries(safescad_analyse_synthetic PUBLIC safescad_common)

add_executable(safescad-analyse main.cpp)
target_link_libraries(safescad-analyse PRIVATE safescad_analyse Threads::Threads)

# Prints the rules' accuracy on synthetic drives and the per-sample processing time.
add_executable(safescad-analyse-eval eval/main.cpp)
target_link_libraries(safescad-analyse-eval PRIVATE safescad_analyse safescad_analyse_synthetic)
