# launcher: safescad-up (process supervision, journey summary). It has no DDS participant.
add_library(safescad_launcher STATIC src/process.cpp src/loop.cpp src/summary.cpp)
target_include_directories(safescad_launcher PUBLIC include)
target_link_libraries(safescad_launcher PUBLIC nlohmann_json::nlohmann_json)
add_executable(safescad-up src/main.cpp)
# safescad_dashboard_report: the journey report's writer (--report), with the live page's own renderer;
# safescad_execute for execute.toml's tau, which the dashboard's take-over countdown shows.
target_link_libraries(safescad-up PRIVATE safescad_launcher safescad_dds safescad_dashboard_report safescad_execute
                                          CLI11::CLI11)
