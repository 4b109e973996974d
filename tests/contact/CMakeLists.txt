# Contact estimation and collision detection (lib/include/nldo/contact/, model/chain_jacobian.hpp).
# KDL's Jacobian, forward kinematics and ChainExternalWrenchEstimator behind plain arrays:
# the host library's adapter (host_sim/kdl_contact.cmake), compiled without EIGEN_NO_MALLOC
# (KDL allocates); the tests keep it.
include(${PROJECT_SOURCE_DIR}/host_sim/kdl_contact.cmake)

# Against KDL: the Jacobian (and finite differences of forward kinematics), the momentum
# observer against ChainExternalWrenchEstimator on the same samples.
nldo_add_gtest(nldo_contact_kdl_tests
  SOURCES test_chain_jacobian.cpp test_momentum_observer.cpp
  LIBS nldo_kdl_contact)
# The wrench estimate and the collision detector, in double and Q<F>.
nldo_add_gtest(nldo_contact_tests SOURCES test_wrench_estimator.cpp test_collision_detector.cpp)
# 1,000 cycles of the whole contact path under a counting operator new.
nldo_add_gtest(nldo_contact_allocation_tests SOURCES test_contact_allocation.cpp)
