# Camera source cost per 640x480 frame (face search, landmarks, pose, eye rules) and resident
# memory beyond the landmark model (prints numbers). Frames come from the test scenes.
if(TARGET safescad_camera_scenes)
  add_executable(bench_camera bench_camera.cpp)
  target_link_libraries(bench_camera PRIVATE safescad_monitor_camera safescad_camera_scenes)
endif()
