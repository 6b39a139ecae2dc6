# safescad_common: the one small library every stage and tool links (DDS layer, QoS
# profiles, topics, clocks, configuration, controller tables, counters, stage plumbing).
# The shipped default controller table is compiled in from its file, so the binaries
# work without the source tree and the file stays the one source of truth.
set(default_table_file ${SAFESCAD_SOURCE_DIR}/deploy/controllers/default.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${default_table_file})
file(READ ${default_table_file} SAFESCAD_DEFAULT_TABLE_JSON)
configure_file(src/default_table_json.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_table_json.cpp @ONLY)
add_library(safescad_common STATIC ${CMAKE_CURRENT_BINARY_DIR}/default_table_json.cpp
  src/dds.cpp src/qos.cpp src/topics.cpp src/stats.cpp src/controller_table.cpp
  src/config.cpp src/stage.cpp src/table_message.cpp src/dds_config.cpp src/table_signature.cpp)
target_include_directories(safescad_common PUBLIC include)
target_link_libraries(safescad_common
  PUBLIC safescad_msgs CycloneDDS::ddsc nlohmann_json::nlohmann_json CLI11::CLI11 spdlog::spdlog
  PRIVATE tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads tinyxml2::tinyxml2)
