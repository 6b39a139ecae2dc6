# synth: the offline controller synthesiser (spec -> design space -> evaluation -> search
# -> export). docs/synthesis.md describes the methods and the spec format.
add_library(safescad_synth STATIC
  src/spec.cpp src/perception.cpp src/scaled_spec.cpp src/design_space.cpp src/evaluate.cpp src/dobrushin_kernels.cpp
  src/search.cpp src/export.cpp src/front_svg.cpp src/prism.cpp src/commands.cpp src/complete.cpp src/dominated.cpp src/population.cpp)
target_include_directories(safescad_synth PUBLIC include)
target_compile_definitions(safescad_synth PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
target_link_libraries(safescad_synth
  PUBLIC safescad_core Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus)
# Numerical kernels: optimise even in RelWithDebInfo (the default -O2 is kept otherwise).
target_compile_options(safescad_synth PRIVATE $<$<NOT:$<CONFIG:Debug>>:-O3>)

add_executable(safescad-synth src/main.cpp)
target_link_libraries(safescad-synth PRIVATE safescad_synth CLI11::CLI11)
