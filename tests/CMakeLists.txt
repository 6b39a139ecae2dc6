# Tests mirror the source tree. Labels: unit, integration (later: fault, multihost, security).
include(GoogleTest)
# safescad_add_unit_test(NAME SOURCES... LIBS ... [CLOSED_LOOP PATTERN...])
# Its tests get the label `unit`; those matching a CLOSED_LOOP gtest pattern (in-process
# journeys of the whole loop, tens of seconds each) get `closedloop` instead, so `unit` stays
# the fast tests of one component. scripts/test.sh runs both in parallel.
function(safescad_add_unit_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;CLOSED_LOOP" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main GTest::gmock)
  if(T_CLOSED_LOOP)
    list(JOIN T_CLOSED_LOOP ":" _loop)
    gtest_discover_tests(${name} TEST_FILTER "-${_loop}" PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
    gtest_discover_tests(${name} TEST_FILTER "${_loop}" PROPERTIES LABELS closedloop DISCOVERY_TIMEOUT 30)
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
  endif()
endfunction()
# Test-time camera scenes from Debian's face photographs (unit, integration, bench): built
# with the camera source (monitor/CMakeLists.txt), so always in CI (scripts/setup.sh --test).
if(TARGET safescad_monitor_camera)
  set(SAFESCAD_TESTDATA_DIR ${CMAKE_BINARY_DIR}/testdata)
  find_library(SAFESCAD_OPENCV_photo opencv_photo REQUIRED)
  find_library(SAFESCAD_OPENCV_imgcodecs opencv_imgcodecs REQUIRED)
  add_library(safescad_camera_scenes STATIC support/camera_scenes.cpp)
  target_include_directories(safescad_camera_scenes PUBLIC support)
  target_link_libraries(safescad_camera_scenes PUBLIC safescad_monitor_camera ${SAFESCAD_OPENCV_photo}
                                                      ${SAFESCAD_OPENCV_imgcodecs})
  target_compile_definitions(safescad_camera_scenes PRIVATE SAFESCAD_TESTDATA_DIR="${SAFESCAD_TESTDATA_DIR}")
endif()
file(GLOB unit_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/unit/*)
foreach(d ${unit_dirs})
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()
add_subdirectory(support)
# Formatting: every C++ source as .clang-format says (scripts/check-format.sh; --fix formats).
add_test(NAME format COMMAND ${SAFESCAD_SOURCE_DIR}/scripts/check-format.sh)
set_tests_properties(format PROPERTIES LABELS format TIMEOUT 120)
# Multi-process suites, each labelled by its folder name.
foreach(suite integration fault multihost security assurance packaging browser soak)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/CMakeLists.txt)
    add_subdirectory(${suite})
  endif()
endforeach()
