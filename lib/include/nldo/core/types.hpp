// Fixed-size Eigen aliases used throughout the core. Nothing here is dynamically sized.
#pragma once

#include <Eigen/Core>

namespace nldo {

template <class Scalar, int N>
using Vec = Eigen::Matrix<Scalar, N, 1>;

template <class Scalar, int Rows, int Cols>
using Mat = Eigen::Matrix<Scalar, Rows, Cols>;

template <class Scalar, int N>
using SquareMat = Eigen::Matrix<Scalar, N, N>;

enum class JointType : unsigned char { kRevolute, kPrismatic };

}  // namespace nldo
