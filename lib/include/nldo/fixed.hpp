// Umbrella for the fixed-point scalar: nldo::fixed::Q<FracBits>, its math functions and its
// Eigen integration.
//
// Order matters: nldo/fixed/q_eigen.hpp (included here) must be seen before any Eigen dense
// code is instantiated with Q. Eigen compiles without it and silently gives wrong results
// (NumTraits<Q>::IsSigned false -> numext::abs is the identity -> wrong pivots). Include this
// header, not q.hpp alone, wherever Q meets Eigen.
#pragma once

#include "nldo/fixed/q.hpp"
#include "nldo/fixed/q_math.hpp"
#include "nldo/fixed/q_eigen.hpp"
