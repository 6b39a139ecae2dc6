# monitor: the first MAPE stage. safescad_monitor holds the plain-value logic (sensor
# sources, the driver/signal/vehicle models, CSV format, journey accounting, config) so it
# is unit-testable without DDS and reusable by a training-data generator; the executable
# only wires it to DDS.
add_library(safescad_monitor STATIC
  src/sample.cpp src/vehicle.cpp src/journey.cpp src/driver_process.cpp src/driver_model.cpp
  src/csv.cpp src/sim_source.cpp src/replay_source.cpp src/config.cpp)
target_include_directories(safescad_monitor PUBLIC include)
target_link_libraries(safescad_monitor PUBLIC safescad_dds spdlog::spdlog nlohmann_json::nlohmann_json)

add_executable(safescad-monitor src/main.cpp)
target_link_libraries(safescad-monitor PRIVATE safescad_monitor safescad_stage)
