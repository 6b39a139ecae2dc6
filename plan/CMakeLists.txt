# plan: the discrete-event controller (library, testable without DDS) and safescad-plan.
add_library(safescad_plan STATIC src/controller.cpp src/config.cpp)
target_include_directories(safescad_plan PUBLIC include)
target_link_libraries(safescad_plan PUBLIC safescad_common)
add_executable(safescad-plan src/main.cpp)
target_link_libraries(safescad-plan PRIVATE safescad_plan)
