// nldo::fixed::Q<FracBits>: the saturating fixed-point scalar (fixed/q_type.hpp), its math
// functions (fixed/q_math.hpp), its fused sums of products (fixed/q_fused.hpp) and its Eigen
// integration (fixed/q_eigen.hpp), always together:
// Eigen compiles with a Q whose traits it has not seen and silently gives wrong results
// (NumTraits<Q>::IsSigned false -> numext::abs is the identity -> wrong pivots), so the type is
// only offered with them.
#pragma once

#include "nldo/fixed/q_type.hpp"
#include "nldo/fixed/q_math.hpp"
#include "nldo/fixed/q_fused.hpp"
#include "nldo/fixed/q_eigen.hpp"
