# Deployment: support library and tools (deploy/CMakeLists.txt), install rules for the
# executables, configuration, DDS profiles, security scripts and systemd units, and
# CPack Debian packages (one per component). Included at the end of the top-level CMakeLists.txt.
add_subdirectory(${CMAKE_CURRENT_LIST_DIR} ${CMAKE_BINARY_DIR}/deploy)
