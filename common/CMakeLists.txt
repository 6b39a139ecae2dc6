# safescad_common: the one small library every stage and tool links (DDS layer, QoS
# profiles, topics, clocks, configuration, controller tables, counters, stage plumbing).
# The shipped default controller table is compiled in from its file, so the binaries
# work without the source tree and the file stays the one source of truth.
set(default_table_file ${SAFESCAD_SOURCE_DIR}/deploy/controllers/default.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${default_table_file})
file(READ ${default_table_file} SAFESCAD_DEFAULT_TABLE_JSON)
configure_file(src/default_table_json.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_table_json.cpp @ONLY)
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
configure_file(src/loopback_config.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.cpp @ONLY)
add_library(safescad_common STATIC ${CMAKE_CURRENT_BINARY_DIR}/default_table_json.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.cpp
  src/dds.cpp src/qos.cpp src/topics.cpp src/stats.cpp src/controller_table.cpp
  src/config.cpp src/stage.cpp src/table_message.cpp src/dds_config.cpp src/table_signature.cpp src/topic_health.cpp)
target_include_directories(safescad_common PUBLIC include)
target_link_libraries(safescad_common
  PUBLIC safescad_msgs CycloneDDS::ddsc nlohmann_json::nlohmann_json CLI11::CLI11 spdlog::spdlog
  PRIVATE tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads tinyxml2::tinyxml2)
