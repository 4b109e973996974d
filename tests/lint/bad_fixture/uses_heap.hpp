// Negative control for check_freestanding.cmake: each line below must be caught.
#include <vector>
inline Eigen::MatrixXd planted_dynamic_matrix();
inline int* planted_heap() { return new int(1); }
