// V^T V by dsyrk (see gram.h).
#include "gpis/solvers/gram.h"

#include <limits>

#include "gpis/error.h"
#include "lapack.h"

namespace gpis::solvers {

Eigen::MatrixXd gram_of_columns(const Eigen::MatrixXd& V) {
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(V.cols(), V.cols());
  if (V.rows() == 0 || V.cols() == 0) return Q;
  if (V.rows() > std::numeric_limits<int>::max() || V.cols() > std::numeric_limits<int>::max())
    throw usage_error("gram of columns: the matrix is too large for BLAS's 32-bit sizes");
  const int m = static_cast<int>(V.cols()), k = static_cast<int>(V.rows());
  const double one = 1.0, zero = 0.0;
  dsyrk_("L", "T", &m, &k, &one, V.data(), &k, &zero, Q.data(), &m);
  Q.triangularView<Eigen::StrictlyUpper>() = Q.transpose();
  return Q;
}

Eigen::SparseMatrix<double> select_columns(const Eigen::SparseMatrix<double>& C, const std::vector<Eigen::Index>& cols) {
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(C.nonZeros()));
  for (std::size_t q = 0; q < cols.size(); ++q) {
    if (cols[q] < 0 || cols[q] >= C.cols()) throw usage_error("select_columns: a column is out of range");
    for (Eigen::SparseMatrix<double>::InnerIterator it(C, cols[q]); it; ++it)
      entries.emplace_back(it.row(), static_cast<Eigen::Index>(q), it.value());
  }
  Eigen::SparseMatrix<double> out(C.rows(), static_cast<Eigen::Index>(cols.size()));
  out.setFromTriplets(entries.begin(), entries.end());
  return out;
}

}  // namespace gpis::solvers
