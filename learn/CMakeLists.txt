# learn: the design-time tools of the `dnn` analyser (docs/dnn.md): training-data generator
# (on the monitor's signal model, which a design-time tool may link and a stage may not),
# trainer, int8 quantiser and robustness verifier. Nothing here runs in the loop.
add_library(safescad_learn STATIC src/data.cpp src/train.cpp src/dnn_design.cpp src/baseline.cpp)
target_include_directories(safescad_learn PUBLIC include)
target_link_libraries(safescad_learn PUBLIC safescad_analyse safescad_monitor Eigen3::Eigen)

add_executable(safescad-learn main.cpp)
target_link_libraries(safescad-learn PRIVATE safescad_learn CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)

# Synthetic driver signals for the analyse tests and the evaluation tool: a test-support
# driver, not the loop's simulator (that lives in monitor/).
add_library(safescad_learn_synthetic STATIC src/synthetic.cpp)
target_include_directories(safescad_learn_synthetic PUBLIC include)
target_link_libraries(safescad_learn_synthetic PUBLIC safescad_dds)

# safescad-analyse-eval: an analyser's confusion, detection lag and per-sample cost on
# scripted drives of the loop's own simulator (the monitor's signal model, which a
# design-time tool may link and a stage may not), and detection-lag perception models.
add_executable(safescad-analyse-eval eval/main.cpp)
target_link_libraries(safescad-analyse-eval PRIVATE safescad_analyse safescad_learn_synthetic safescad_monitor safescad_synth CLI11::CLI11
                      nlohmann_json::nlohmann_json)

# safescad-dnn-tail: per-driver diagnosis of the dnn analyser in the in-process loop
# (validate's InProcessLoop): who is misread and why (docs/dnn.md).
add_executable(safescad-dnn-tail eval/tail_main.cpp)
target_link_libraries(safescad-dnn-tail PRIVATE safescad_validate safescad_learn CLI11::CLI11)
