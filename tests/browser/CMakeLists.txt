# Browser tests of the dashboard and of its reports (safescad-up / safescad-validate --report): Debian's
# headless Chromium driven through chromedriver's WebDriver protocol (tests/browser/webdriver.cpp). Screenshots land
# in artefacts/ here.
add_executable(test_dashboard_browser test_dashboard_browser.cpp test_report_browser.cpp webdriver.cpp)
target_link_libraries(test_dashboard_browser PRIVATE safescad_test_harness safescad_dashboard_report PkgConfig::CPPHTTPLIB
                                             GTest::gtest_main)
target_compile_definitions(test_dashboard_browser PRIVATE SAFESCAD_ARTEFACT_DIR="${CMAKE_CURRENT_BINARY_DIR}/artefacts")
add_dependencies(test_dashboard_browser safescad-dashboard safescad-up safescad-monitor safescad-analyse safescad-plan
                 safescad-execute safescad-synth safescad-validate safescad-adapt)
gtest_discover_tests(test_dashboard_browser PROPERTIES LABELS browser TIMEOUT 120 DISCOVERY_TIMEOUT 30)
