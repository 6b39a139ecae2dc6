# Unit tests of the dashboard library (docs/dashboard.md): ticks, the observer's JSON, the
# front loader and the HTTP server (real sockets on loopback, no DDS).
safescad_add_unit_test(dashboard_test SOURCES ticks_test.cpp observer_test.cpp front_test.cpp server_test.cpp report_test.cpp
                       LIBS safescad_dashboard PkgConfig::CPPHTTPLIB)
target_compile_definitions(dashboard_test PRIVATE SAFESCAD_SOURCE_DIR="${SAFESCAD_SOURCE_DIR}")
