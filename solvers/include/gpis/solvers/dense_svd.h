#pragma once
// The singular values and the full right singular basis of a dense matrix, by LAPACK's dgesvd
// (OpenBLAS). Eigen's JacobiSVD took 20-28 % of a 2-D ranking in the conditional passes'
// rotations (libgrasp/src/conditional_line_pass.h); dgesvd is 2-2.5x faster on their 25 x 24 to
// 25 x 74 blocks and agrees with it to round-off (docs/benchmarks.md, issue 20, session 27).
// Callers that need results independent of the thread count run it under BlasThreads(1).
#include <Eigen/Dense>

namespace gpis::solvers {

struct RightSingularBasis {
  Eigen::VectorXd singular_values;  // min(rows, cols), decreasing
  Eigen::MatrixXd V;                // cols x cols, orthogonal: A = U diag(singular_values) V^T
};

// Throws a Numerical error when dgesvd does not converge, a Usage error on non-finite entries.
RightSingularBasis right_singular_basis(const Eigen::MatrixXd& A);

}  // namespace gpis::solvers
