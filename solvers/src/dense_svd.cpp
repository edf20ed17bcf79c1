#include "gpis/solvers/dense_svd.h"

#include <string>
#include <vector>

#include "gpis/error.h"
#include "lapack.h"

namespace gpis::solvers {

RightSingularBasis right_singular_basis(const Eigen::MatrixXd& A) {
  RightSingularBasis out;
  const int m = static_cast<int>(A.rows()), n = static_cast<int>(A.cols());
  out.V = Eigen::MatrixXd::Identity(n, n);
  if (m == 0 || n == 0) return out;
  if (!A.allFinite()) throw usage_error("singular value decomposition: the matrix has non-finite entries");
  Eigen::MatrixXd a = A;  // dgesvd overwrites its input
  out.singular_values.resize(std::min(m, n));
  Eigen::MatrixXd vt(n, n);
  double u_unused = 0.0, query = 0.0;
  const int ldu = 1;
  int lwork = -1, info = 0;
  dgesvd_("N", "A", &m, &n, a.data(), &m, out.singular_values.data(), &u_unused, &ldu, vt.data(), &n, &query, &lwork,
          &info);
  lwork = std::max(1, static_cast<int>(query));
  std::vector<double> work(static_cast<std::size_t>(lwork));
  dgesvd_("N", "A", &m, &n, a.data(), &m, out.singular_values.data(), &u_unused, &ldu, vt.data(), &n, work.data(),
          &lwork, &info);
  if (info > 0)
    throw numerical_error("singular value decomposition: dgesvd did not converge (" + std::to_string(info) +
                          " superdiagonals left)");
  if (info < 0) throw usage_error("singular value decomposition: dgesvd rejected argument " + std::to_string(-info));
  out.V = vt.transpose();
  return out;
}

}  // namespace gpis::solvers
