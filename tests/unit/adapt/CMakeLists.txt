# Unit tests of run-time adaptation (docs/adaptation.md).
safescad_add_unit_test(adapt_estimator_test SOURCES estimator_test.cpp LIBS safescad_adapt)
safescad_add_unit_test(adapt_adaptation_test SOURCES adaptation_test.cpp LIBS safescad_adapt)
