# The libFuzzer build of the fuzz targets (configured by ../CMakeLists.txt with clang++):
# the parsers' sources are compiled again here, instrumented for coverage and with
# AddressSanitizer + UBSan, so the fuzzer sees inside them. toml++ is used header-only
# here (the system library is a g++ build without instrumentation), so the TOML parser is
# fuzzed too. No -Werror: clang warns about things g++ does not, and the product build
# (g++, -Werror) is the one that must be clean.
cmake_minimum_required(VERSION 3.25)
project(safescad_fuzzers LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(CycloneDDS 0.10 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(tinyxml2 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

set(S ${SAFESCAD_SOURCE_DIR})
add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
                    -Wall -Wextra)
add_link_options(-fsanitize=address,undefined)
include_directories(${S}/common/core/include ${S}/common/dds/include ${S}/monitor/include ${S}/analyse/include ${S}/plan/include
                    ${S}/execute/include ${S}/synth/include ${SAFESCAD_IDL_INCLUDE})

add_library(fz_common STATIC ${SAFESCAD_DEFAULT_TABLE_CPP}
  ${S}/common/core/src/config.cpp ${S}/common/core/src/controller_table.cpp ${S}/common/dds/src/dds_config.cpp
  ${S}/common/dds/src/topics.cpp ${S}/common/dds/src/qos.cpp ${S}/common/core/src/stats.cpp
  ${S}/common/core/src/markup.cpp)
target_link_libraries(fz_common PUBLIC CycloneDDS::ddsc nlohmann_json::nlohmann_json spdlog::spdlog
                      OpenSSL::Crypto tinyxml2::tinyxml2 Threads::Threads)
add_library(fz_monitor STATIC
  ${S}/monitor/src/sample.cpp ${S}/monitor/src/vehicle.cpp ${S}/monitor/src/journey.cpp
  ${S}/monitor/src/driver_process.cpp ${S}/monitor/src/driver_model.cpp ${S}/monitor/src/csv.cpp
  ${S}/monitor/src/sim_source.cpp ${S}/monitor/src/replay_source.cpp ${S}/monitor/src/config.cpp)
target_link_libraries(fz_monitor PUBLIC fz_common)
add_library(fz_analyse STATIC
  ${S}/analyse/src/features.cpp ${S}/analyse/src/analyser.cpp ${S}/analyse/src/oracle.cpp
  ${S}/analyse/src/rules.cpp ${S}/analyse/src/pipeline.cpp ${S}/analyse/src/dnn_model.cpp ${S}/analyse/src/dnn.cpp
  ${S}/analyse/src/baseline.cpp)
target_compile_definitions(fz_analyse PRIVATE SAFESCAD_DEPLOY_DIR="${S}/deploy")
target_link_libraries(fz_analyse PUBLIC fz_common Eigen3::Eigen)
add_library(fz_plan STATIC ${S}/plan/src/controller.cpp ${S}/plan/src/config.cpp)
target_link_libraries(fz_plan PUBLIC fz_common)
add_library(fz_execute STATIC ${S}/execute/src/executor.cpp ${S}/execute/src/config.cpp)
target_link_libraries(fz_execute PUBLIC fz_common)
add_library(fz_synth STATIC ${S}/synth/src/spec.cpp ${S}/synth/src/perception.cpp ${S}/synth/src/scaled_spec.cpp)
target_compile_definitions(fz_synth PRIVATE SAFESCAD_SOURCE_DIR="${S}")
target_link_libraries(fz_synth PUBLIC fz_common Eigen3::Eigen)

set(libs_monitor_config fz_monitor)
set(libs_analyse_config fz_analyse)
set(libs_plan_config fz_plan)
set(libs_execute_config fz_execute)
set(libs_synth_spec fz_synth)
set(libs_controller_table fz_common)
set(libs_csv_replay fz_monitor)
set(libs_dnn_model fz_analyse)
set(libs_dnn_regions fz_analyse)
set(libs_dds_config fz_common)
# The adaptation process's state file (adapt/src/state.cpp needs only the spec and tables).
add_library(fz_adapt STATIC ${S}/adapt/src/state.cpp)
target_include_directories(fz_adapt PUBLIC ${S}/adapt/include)
target_link_libraries(fz_adapt PUBLIC fz_synth)
set(libs_adapt_state fz_adapt)
foreach(t ${SAFESCAD_FUZZ_TARGETS})
  add_executable(fuzz_${t} ${S}/fuzz/targets/${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE ${libs_${t}})
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
