# dashboard: the read-only live view and front explorer (docs/dashboard.md). The library
# (observer, front loader, HTTP server, ticks) is plain-value code the unit tests drive
# without DDS; safescad-dashboard wires it to DDS readers. HTTP: Debian's cpp-httplib
# (libcpp-httplib-dev; a compiled library there, so its flags come from pkg-config).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)

# Every page, script and style sheet is compiled into the binary (no file is served from
# disk, nothing is fetched from elsewhere). Regenerated when an asset changes.
set(_asset_dir ${CMAKE_CURRENT_SOURCE_DIR}/assets)
set(_assets index.html front.html app.css plot.js view.js live.js front.js report.js validation.js)
set(_asset_files)
foreach(_a ${_assets})
  list(APPEND _asset_files ${_asset_dir}/${_a})
endforeach()
string(REPLACE ";" "," _asset_arg "${_assets}")
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp)
add_custom_command(OUTPUT ${_gen}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_gen} -DDIR=${_asset_dir} -DFILES=${_asset_arg} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${_asset_files} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the dashboard's assets")

# The embedded assets and the self-contained report writer, apart: safescad-up --report and
# safescad-validate --report link this alone (no HTTP library, no DDS readers).
add_library(safescad_dashboard_report STATIC src/report.cpp ${_gen})
target_include_directories(safescad_dashboard_report PUBLIC include)
target_link_libraries(safescad_dashboard_report PUBLIC safescad_core nlohmann_json::nlohmann_json)
add_library(safescad_dashboard STATIC src/ticks.cpp src/observer.cpp src/front.cpp src/server.cpp)
target_include_directories(safescad_dashboard PUBLIC include)
target_link_libraries(safescad_dashboard PUBLIC safescad_common safescad_dashboard_report
                      PRIVATE PkgConfig::CPPHTTPLIB Threads::Threads)
add_executable(safescad-dashboard src/main.cpp)
target_link_libraries(safescad-dashboard PRIVATE safescad_dashboard)
target_compile_definitions(safescad-dashboard PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
