# safescad-bench-loop: end-to-end latency (sensor sample -> actuator command) of the real
# four-process loop, beside ddsperf's ping/pong floor, plus CPU and memory per stage.
add_executable(safescad-bench-loop bench_loop.cpp)
target_link_libraries(safescad-bench-loop PRIVATE safescad_dds safescad_launcher CLI11::CLI11)
