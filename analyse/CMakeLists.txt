# analyse: sensor samples -> sliding-window features -> analyser (oracle, rules, dnn)
# -> Attentiveness. The library holds the plain-value pipeline (unit-testable without DDS)
# and the node that wires it to DDS; safescad-analyse's main only runs the node. Design-time
# tools (evaluation, synthetic drivers, model writing) live in learn/. See docs/analyse.md.
add_library(safescad_analyse STATIC
  src/features.cpp src/analyser.cpp src/oracle.cpp src/rules.cpp src/pipeline.cpp
  src/dnn_model.cpp src/dnn.cpp src/baseline.cpp src/node.cpp)
target_include_directories(safescad_analyse PUBLIC include)
target_link_libraries(safescad_analyse PUBLIC safescad_stage Eigen3::Eigen nlohmann_json::nlohmann_json)
# Relative model paths fall back to the source tree's deploy/ (docs/dnn.md).
target_compile_definitions(safescad_analyse PRIVATE SAFESCAD_DEPLOY_DIR="${SAFESCAD_SOURCE_DIR}/deploy")

add_executable(safescad-analyse src/main.cpp)
target_link_libraries(safescad-analyse PRIVATE safescad_analyse Threads::Threads)
