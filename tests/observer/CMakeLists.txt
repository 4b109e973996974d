# One translation unit: the three files instantiate the same SCARA controller and observers.
nldo_add_gtest(nldo_observer_tests
  SOURCES test_observer.cpp test_special_cases.cpp test_scalar_agreement.cpp
  LIBS nldo::sim ONE_TU)
nldo_add_gtest(nldo_allocation_tests SOURCES test_allocation.cpp LIBS nldo::sim)

# The chain observer's tau_d^ in Q<F> within the bound of nldo/analysis/step_error_bound.hpp:
# one update from seeded states, and a replay of a double closed-loop run (the PUMA study's plant).
nldo_add_gtest(nldo_chain_observer_fixed_tests SOURCES test_chain_observer_fixed.cpp
  LIBS nldo::sim nldo_sim_puma_plant LABEL integration)
