# Operator tools.
add_executable(safescad-table safescad-table.cpp)
target_link_libraries(safescad-table PRIVATE safescad_stage safescad_signing)
