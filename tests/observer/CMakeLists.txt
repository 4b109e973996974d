# One translation unit: the three files instantiate the same SCARA controller and observers.
nldo_add_gtest(nldo_observer_tests
  SOURCES test_observer.cpp test_special_cases.cpp test_scalar_agreement.cpp
  LIBS nldo::sim ONE_TU)
nldo_add_gtest(nldo_allocation_tests SOURCES test_allocation.cpp LIBS nldo::sim)
