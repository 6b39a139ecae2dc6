safescad_add_unit_test(test_validate SOURCES test_stats.cpp test_confusion.cpp test_loop.cpp test_prediction.cpp test_report.cpp test_driver_perception.cpp test_tail.cpp
  LIBS safescad_validate)
