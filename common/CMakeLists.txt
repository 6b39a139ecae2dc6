# common/: the small shared code of the stages and tools, split by what it depends on, so
# that each target links only what it uses (docs/architecture.md):
#   safescad_core     configuration (strict TOML), controller tables, clocks, Result, counters
#                     (the offline tools, synth among them, need only this);
#   safescad_dds      the one RAII layer over the Cyclone DDS C API, QoS profiles, topics, the
#                     per-topic accounting, the table message and the Cyclone XML check;
#   safescad_signing  table signatures (OpenSSL) and TableTrust, the planner's and adapt's policy;
#   safescad_stage    the stage runtime: common options, logging, signals, stats file.
# safescad_common is all four, for the stage executables and the tests.

# The shipped default controller table is compiled in from its file, so the binaries
# work without the source tree and the file stays the one source of truth.
set(default_table_file ${SAFESCAD_SOURCE_DIR}/deploy/controllers/default.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${default_table_file})
file(READ ${default_table_file} SAFESCAD_DEFAULT_TABLE_JSON)
configure_file(core/src/default_table_json.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_table_json.cpp @ONLY)
add_library(safescad_core STATIC ${CMAKE_CURRENT_BINARY_DIR}/default_table_json.cpp
  core/src/config.cpp core/src/controller_table.cpp core/src/markup.cpp core/src/stats.cpp core/src/thread_pool.cpp)
target_include_directories(safescad_core PUBLIC core/include)
target_link_libraries(safescad_core PUBLIC nlohmann_json::nlohmann_json
  PRIVATE tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads)

# The loopback Cyclone profile, inline: one line, no prolog, no comments (an inline
# CYCLONEDDS_URI is also split at commas outside the XML, so comments must go).
set(loopback_file ${SAFESCAD_SOURCE_DIR}/deploy/cyclonedds/loopback.xml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${loopback_file})
file(READ ${loopback_file} _xml)
string(REGEX REPLACE "<\\?xml[^>]*\\?>" "" _xml "${_xml}")
string(REGEX REPLACE "<!--([^-]|-[^-])*-->" "" _xml "${_xml}")
string(REGEX REPLACE " xmlns=\"[^\"]*\"" "" _xml "${_xml}")
string(REGEX REPLACE ">[ \t\r\n]+" ">" _xml "${_xml}")
string(REGEX REPLACE "[ \t\r\n]+<" "<" _xml "${_xml}")
string(STRIP "${_xml}" SAFESCAD_LOOPBACK_XML)
configure_file(dds/src/loopback_config.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.cpp @ONLY)
add_library(safescad_dds STATIC ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.cpp
  dds/src/dds.cpp dds/src/qos.cpp dds/src/topics.cpp dds/src/topic_health.cpp dds/src/table_message.cpp
  dds/src/dds_config.cpp)
target_include_directories(safescad_dds PUBLIC dds/include)
target_link_libraries(safescad_dds PUBLIC safescad_core safescad_msgs CycloneDDS::ddsc spdlog::spdlog
  PRIVATE tinyxml2::tinyxml2)

add_library(safescad_signing STATIC signing/src/table_signature.cpp signing/src/table_trust.cpp)
target_include_directories(safescad_signing PUBLIC signing/include)
target_link_libraries(safescad_signing PUBLIC safescad_core safescad_dds PRIVATE OpenSSL::Crypto)

add_library(safescad_stage STATIC stage/src/stage.cpp stage/src/stage_loop.cpp)
target_include_directories(safescad_stage PUBLIC stage/include)
target_link_libraries(safescad_stage PUBLIC safescad_dds CLI11::CLI11 spdlog::spdlog PRIVATE Threads::Threads)

add_library(safescad_common INTERFACE)
target_link_libraries(safescad_common INTERFACE safescad_core safescad_dds safescad_signing safescad_stage)
