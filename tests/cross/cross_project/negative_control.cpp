// NEGATIVE CONTROL for the cross link check: a dynamic-size Eigen matrix (and no
// EIGEN_NO_MALLOC) must pull malloc/free/_sbrk into the image, and check_no_malloc.cmake must
// report it. If this image ever links clean, the checker proves nothing.
// Only linked, never run.

#ifdef EIGEN_NO_MALLOC
#error "the negative control must be built without EIGEN_NO_MALLOC"
#endif

#include <Eigen/Core>

namespace {
volatile int g_size = 3;
}

int main() {
  const Eigen::MatrixXf m = Eigen::MatrixXf::Identity(g_size, g_size);
  return m.trace() == 3.0f ? 0 : 1;
}
