# learn: the design-time tools of the `dnn` analyser (docs/dnn.md): training-data generator
# (on the monitor's signal model, which a design-time tool may link and a stage may not),
# trainer, int8 quantiser and robustness verifier. Nothing here runs in the loop.
add_library(safescad_learn STATIC src/data.cpp src/train.cpp)
target_include_directories(safescad_learn PUBLIC include)
target_link_libraries(safescad_learn PUBLIC safescad_analyse safescad_monitor Eigen3::Eigen)

add_executable(safescad-learn main.cpp)
target_link_libraries(safescad-learn PRIVATE safescad_learn CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
