#include "btrf/forest/tree_grower.h"

#include <cstdlib>

namespace btrf {

double balanceObjective(int64_t left, int64_t right) {
  const int64_t n = left + right;
  return n > 0 ? static_cast<double>(std::llabs(left - right)) / static_cast<double>(n) : 0.0;
}

double varianceObjective(int64_t left, const Eigen::Vector3d& left_sum, double left_sq, int64_t right,
                         const Eigen::Vector3d& right_sum, double right_sq) {
  const double n = static_cast<double>(left + right);
  if (n <= 0) return 0.0;
  auto v = [](int64_t k, const Eigen::Vector3d& s, double q) {
    return k > 0 ? std::max(0.0, q / k - (s / static_cast<double>(k)).squaredNorm()) : 0.0;
  };
  return left / n * v(left, left_sum, left_sq) + right / n * v(right, right_sum, right_sq);
}

}  // namespace btrf
