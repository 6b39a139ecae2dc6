# adapt: personalised adaptation at run time (docs/adaptation.md): online estimation of the
# driver's rates, deviation test, background re-synthesis and the swap rule; and the
# safescad-adapt process (its configuration, state file and input tracking in process.cpp,
# testable without DDS; the DDS node in node.cpp, which main.cpp runs).
# Boost.Math (header-only here) supplies the Gamma quantile (libboost-math-dev).
find_package(Boost 1.74 REQUIRED)
add_library(safescad_adapt STATIC src/estimator.cpp src/simulate.cpp src/resynthesis.cpp src/adapter.cpp src/process.cpp
            src/state.cpp src/node.cpp)
target_include_directories(safescad_adapt PUBLIC include)
target_link_libraries(safescad_adapt PUBLIC safescad_synth safescad_stage safescad_signing Threads::Threads PRIVATE Boost::headers)
add_executable(safescad-adapt src/main.cpp)
target_link_libraries(safescad-adapt PRIVATE safescad_adapt)
