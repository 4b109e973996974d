# nldo::fixed::Q: arithmetic, fused sums of products, math functions and Eigen integration
# (the Eigen one is the slow one to compile).
nldo_add_gtest(nldo_fixed_tests SOURCES test_q_arith.cpp test_q_math.cpp test_q_eigen.cpp test_trig.cpp
               test_q_fused.cpp)
