# validate: closed-loop validation (docs/validation.md). The library holds the in-process
# loop (a discrete-event simulation over the four stage libraries), the statistics, the
# synthesiser's prediction, the confusion matrix, the DDS journey runner and the report;
# safescad-validate only parses the command line.
add_library(safescad_validate STATIC
  src/stats.cpp src/confusion.cpp src/loop.cpp src/prediction.cpp src/report.cpp src/dds_runner.cpp src/driver_perception.cpp
  src/tail.cpp)
target_include_directories(safescad_validate PUBLIC include)
target_link_libraries(safescad_validate
  PUBLIC safescad_monitor safescad_analyse safescad_plan safescad_execute safescad_synth safescad_launcher
         nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus)
add_executable(safescad-validate main.cpp)
# safescad_dashboard_report: the --report page (self-contained HTML, the dashboard's plotting code).
target_link_libraries(safescad-validate PRIVATE safescad_validate safescad_dashboard_report CLI11::CLI11)
