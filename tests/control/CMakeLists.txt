# The computed-torque law, the torque limits and the joint controller step (nldo/control/).
nldo_add_gtest(nldo_control_tests SOURCES test_controller.cpp LIBS nldo::sim)

# The PUMA 560's whole step in the certified Q format, closed loop against a double plant (the
# PUMA study's, nldo_sim/puma_plant.hpp).
nldo_add_gtest(nldo_chain_fixed_loop_tests SOURCES test_chain_fixed_loop.cpp LIBS nldo_sim_puma_plant
  LABEL integration)

# The chain's computed torque in Q<F> within the bound of nldo/analysis/step_error_bound.hpp.
nldo_add_gtest(nldo_chain_ctc_fixed_tests SOURCES test_chain_ctc_fixed.cpp)
