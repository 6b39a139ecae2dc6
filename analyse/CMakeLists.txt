# analyse: sensor samples -> sliding-window features -> analyser (oracle, rules, dnn)
# -> Attentiveness. The library is plain values (unit-testable without DDS); main.cpp wires
# it to DDS. See docs/analyse.md.
add_library(safescad_analyse STATIC
  src/features.cpp src/analyser.cpp src/oracle.cpp src/rules.cpp src/pipeline.cpp
  src/dnn_model.cpp src/dnn.cpp)
target_include_directories(safescad_analyse PUBLIC include)
target_link_libraries(safescad_analyse PUBLIC safescad_common Eigen3::Eigen nlohmann_json::nlohmann_json)
# Relative model paths fall back to the source tree's deploy/ (docs/dnn.md).
target_compile_definitions(safescad_analyse PRIVATE SAFESCAD_DEPLOY_DIR="${SAFESCAD_SOURCE_DIR}/deploy")

# Synthetic driver signals for tests and the evaluation tool (not used by the stage itself).
add_library(safescad_analyse_synthetic STATIC src/synthetic.cpp)
target_include_directories(safescad_analyse_synthetic PUBLIC include)
target_link_libraries(safescad_analyse_synthetic PUBLIC safescad_common)

add_executable(safescad-analyse main.cpp)
target_link_libraries(safescad-analyse PRIVATE safescad_analyse Threads::Threads)

# Prints an analyser's confusion, detection lag and per-sample cost on scripted drives of the
# loop's own simulator (monitor signal model; a design-time tool, not a stage: the stage
# itself shares nothing with monitor) and writes detection-lag perception models.
add_executable(safescad-analyse-eval eval/main.cpp)
target_link_libraries(safescad-analyse-eval PRIVATE safescad_analyse safescad_analyse_synthetic safescad_monitor CLI11::CLI11 nlohmann_json::nlohmann_json)
