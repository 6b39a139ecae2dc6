# execute: plans -> effector commands, take-over window and MRM (the executor, plain values;
# the node that wires it to DDS) and safescad-execute, whose main only runs the node.
add_library(safescad_execute STATIC src/executor.cpp src/config.cpp src/node.cpp)
target_include_directories(safescad_execute PUBLIC include)
target_link_libraries(safescad_execute PUBLIC safescad_stage)
add_executable(safescad-execute src/main.cpp)
target_link_libraries(safescad-execute PRIVATE safescad_execute)
