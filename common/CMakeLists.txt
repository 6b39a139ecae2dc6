# safescad_common: the one small library every stage and tool links (DDS layer, QoS
# profiles, topics, clocks, configuration, controller tables, counters, stage plumbing).
add_library(safescad_common STATIC
  src/dds.cpp src/qos.cpp src/topics.cpp src/stats.cpp src/controller_table.cpp
  src/config.cpp src/stage.cpp src/table_message.cpp)
target_include_directories(safescad_common PUBLIC include)
target_link_libraries(safescad_common
  PUBLIC safescad_msgs CycloneDDS::ddsc nlohmann_json::nlohmann_json CLI11::CLI11 spdlog::spdlog
  PRIVATE tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads)
