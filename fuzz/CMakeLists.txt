# Fuzz targets for every parser of outside input (libFuzzer's LLVMFuzzerTestOneInput, one
# file per parser in targets/), seeded with the corpora in corpus/<target>/ (the shipped
# files from deploy/ plus edge cases and the regression input of every fixed finding).
#
# Two builds of the same targets:
# - replay (always, g++): every corpus file once through the product build; CTest
#   fuzz.replay.<target>, label fuzz.
# - libFuzzer (when clang++ and libclang-rt-14-dev work): a separate CMake project in
#   clang/ (ExternalProject: one project cannot use two C++ compilers) builds the parsers
#   and targets with -fsanitize=fuzzer,address,undefined; CTest fuzz.<target> runs each for
#   a few seconds (label fuzz). scripts/fuzz.sh runs them for longer.
set(SAFESCAD_FUZZ_TARGETS
  monitor_config analyse_config plan_config execute_config synth_spec
  controller_table csv_replay dnn_model dnn_regions dds_config adapt_state)
set(fuzz_libs_monitor_config safescad_monitor)
set(fuzz_libs_analyse_config safescad_analyse)
set(fuzz_libs_plan_config safescad_plan)
set(fuzz_libs_execute_config safescad_execute)
set(fuzz_libs_synth_spec safescad_synth)
set(fuzz_libs_controller_table safescad_common)
set(fuzz_libs_csv_replay safescad_monitor)
set(fuzz_libs_dnn_model safescad_analyse)
set(fuzz_libs_dnn_regions safescad_analyse)
set(fuzz_libs_dds_config safescad_common)
set(fuzz_libs_adapt_state safescad_adapt)
string(REPLACE ";" "," SAFESCAD_FUZZ_TARGETS_CSV "${SAFESCAD_FUZZ_TARGETS}")
set(SAFESCAD_FUZZ_SECONDS 3 CACHE STRING "libFuzzer run time of each fuzz.<target> CTest test (s)")

foreach(t ${SAFESCAD_FUZZ_TARGETS})
  add_executable(fuzz_replay_${t} targets/${t}.cpp replay_main.cpp)
  target_link_libraries(fuzz_replay_${t} PRIVATE ${fuzz_libs_${t}})
  set_target_properties(fuzz_replay_${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  add_test(NAME fuzz.replay.${t} COMMAND fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
  set_tests_properties(fuzz.replay.${t} PROPERTIES LABELS fuzz TIMEOUT 60)
endforeach()

# libFuzzer needs clang; the check links a one-line target so a clang without the runtime
# (libclang-rt-14-dev) is reported here rather than as a build failure.
find_program(SAFESCAD_CLANGXX NAMES clang++-14 clang++)
find_program(SAFESCAD_CLANG NAMES clang-14 clang)
set(SAFESCAD_LIBFUZZER OFF)
if(SAFESCAD_CLANGXX AND SAFESCAD_CLANG)
  set(_probe ${CMAKE_CURRENT_BINARY_DIR}/probe.cpp)
  file(WRITE ${_probe} "#include <cstddef>\n#include <cstdint>\nextern \"C\" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }\n")
  execute_process(COMMAND ${SAFESCAD_CLANGXX} -std=c++20 -fsanitize=fuzzer,address,undefined ${_probe}
                          -o ${CMAKE_CURRENT_BINARY_DIR}/probe
                  RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_VARIABLE _err)
  if(_rc EQUAL 0)
    set(SAFESCAD_LIBFUZZER ON)
  else()
    message(STATUS "fuzz: ${SAFESCAD_CLANGXX} cannot link libFuzzer (install libclang-rt-14-dev): only the replay tests")
  endif()
else()
  message(STATUS "fuzz: no clang++: only the replay tests (install clang and libclang-rt-14-dev)")
endif()

if(SAFESCAD_LIBFUZZER)
  include(ExternalProject)
  set(_fz ${CMAKE_CURRENT_BINARY_DIR}/clang)
  ExternalProject_Add(safescad_fuzzers
    SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/clang
    BINARY_DIR ${_fz}
    CMAKE_ARGS -DCMAKE_CXX_COMPILER=${SAFESCAD_CLANGXX} -DCMAKE_C_COMPILER=${SAFESCAD_CLANG}
               -DCMAKE_CXX_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
               -DCMAKE_BUILD_TYPE=RelWithDebInfo
               -DSAFESCAD_SOURCE_DIR=${SAFESCAD_SOURCE_DIR}
               -DSAFESCAD_IDL_INCLUDE=${CMAKE_BINARY_DIR}/idl
               -DSAFESCAD_DEFAULT_TABLE_CPP=${CMAKE_BINARY_DIR}/common/default_table_json.cpp
               "-DSAFESCAD_FUZZ_TARGETS=${SAFESCAD_FUZZ_TARGETS_CSV}"
    LIST_SEPARATOR ,
    INSTALL_COMMAND ""
    DEPENDS safescad_msgs safescad_core safescad_dds)
  # The clang build compiles the parsers' sources from the source tree: its build step runs
  # again when one of them changes (not on every build, as BUILD_ALWAYS would).
  file(GLOB_RECURSE _fz_inputs CONFIGURE_DEPENDS
       ${SAFESCAD_SOURCE_DIR}/common/*.cpp ${SAFESCAD_SOURCE_DIR}/common/*.hpp
       ${SAFESCAD_SOURCE_DIR}/monitor/*.cpp ${SAFESCAD_SOURCE_DIR}/monitor/*.hpp
       ${SAFESCAD_SOURCE_DIR}/analyse/*.cpp ${SAFESCAD_SOURCE_DIR}/analyse/*.hpp
       ${SAFESCAD_SOURCE_DIR}/plan/*.cpp ${SAFESCAD_SOURCE_DIR}/plan/*.hpp
       ${SAFESCAD_SOURCE_DIR}/execute/*.cpp ${SAFESCAD_SOURCE_DIR}/execute/*.hpp
       ${SAFESCAD_SOURCE_DIR}/synth/*.cpp ${SAFESCAD_SOURCE_DIR}/synth/*.hpp
       ${SAFESCAD_SOURCE_DIR}/adapt/*.cpp ${SAFESCAD_SOURCE_DIR}/adapt/*.hpp
       ${CMAKE_CURRENT_SOURCE_DIR}/targets/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/clang/*)
  ExternalProject_Add_StepDependencies(safescad_fuzzers build ${_fz_inputs} ${CMAKE_BINARY_DIR}/idl/safescad.h)
  foreach(t ${SAFESCAD_FUZZ_TARGETS})
    # A fresh output corpus per run (libFuzzer writes new inputs into its first directory:
    # never the checked-in one); crashes go to artifacts/ with the target's name.
    set(_work ${CMAKE_CURRENT_BINARY_DIR}/work/${t})
    add_test(NAME fuzz.${t}
      COMMAND sh -c "rm -rf '${_work}' && mkdir -p '${_work}' '${CMAKE_CURRENT_BINARY_DIR}/artifacts' && exec '${_fz}/fuzz_${t}' -max_total_time=${SAFESCAD_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/artifacts/${t}-' '${_work}' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t}'")
    set_tests_properties(fuzz.${t} PROPERTIES LABELS fuzz TIMEOUT 120
                         ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  endforeach()
endif()
