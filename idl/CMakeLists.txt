# Generated C types for all topics, compiled once into a static library.
idlc_generate(TARGET safescad_idl_gen FILES safescad.idl)
add_library(safescad_msgs STATIC ${CMAKE_CURRENT_BINARY_DIR}/safescad.c)
target_link_libraries(safescad_msgs PRIVATE safescad_idl_gen PUBLIC CycloneDDS::ddsc)
target_include_directories(safescad_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(safescad_msgs PROPERTIES POSITION_INDEPENDENT_CODE ON)
