# Unit tests of the design-time learning tools (tiny models: the whole run takes seconds).
safescad_add_unit_test(learn_unit_tests SOURCES test_learn.cpp LIBS safescad_learn)
