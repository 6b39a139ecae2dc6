# The Debian packages as a user gets them (label packaging): cpack builds them once, then
# the test checks their metadata, maintainer scripts and files, verifies the systemd units,
# and starts the four services' command lines from the extracted packages as one loop.
# One CTest test for the whole binary: its cases share the packages built by the first.
# (deploy/packaging.cmake, which defines the packages, is included after tests/.)
add_executable(test_packages test_packages.cpp)
target_link_libraries(test_packages PRIVATE safescad_launcher safescad_test_harness nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(test_packages PRIVATE SAFESCAD_BUILD_DIR="${CMAKE_BINARY_DIR}")
add_test(NAME packaging COMMAND test_packages)
set_tests_properties(packaging PROPERTIES LABELS packaging TIMEOUT 600)
