# execute: plans -> effector commands, take-over window and MRM (library + safescad-execute).
add_library(safescad_execute STATIC src/executor.cpp src/config.cpp)
target_include_directories(safescad_execute PUBLIC include)
target_link_libraries(safescad_execute PUBLIC safescad_common)
add_executable(safescad-execute src/main.cpp)
target_link_libraries(safescad-execute PRIVATE safescad_execute)
