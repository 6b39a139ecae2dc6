# plan: the discrete-event controller (plain values, testable without DDS), the planner node
# that wires it to DDS, and safescad-plan, whose main only runs the node.
add_library(safescad_plan STATIC src/controller.cpp src/config.cpp src/node.cpp)
target_include_directories(safescad_plan PUBLIC include)
target_link_libraries(safescad_plan PUBLIC safescad_stage safescad_signing)
add_executable(safescad-plan src/main.cpp)
target_link_libraries(safescad-plan PRIVATE safescad_plan)
