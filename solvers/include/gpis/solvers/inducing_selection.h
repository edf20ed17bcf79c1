#pragma once
// Choosing the inducing (sor) or active (sod) subset of the training
// observations, and the partial pivoted Cholesky factorisation both the
// greedy rule and the cg preconditioner use.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gpis/solvers/solver.h"

namespace gpis::solvers {

// The m chosen observation indices, in the order chosen, and the prior
// covariance columns K(:, indices) (size() x m, without noise) when the rule
// computed them on the way (farthest, greedy), else empty.
struct InducingSet {
  std::vector<Eigen::Index> indices;
  Eigen::MatrixXd columns;
};

// rule: "random" (uniform without replacement, seeded),
//       "farthest" (farthest-point sampling in the kernel's feature space:
//          d(i,j)^2 = K_ii + K_jj - 2 K_ij, the RKHS distance between k(x_i,.)
//          and k(x_j,.); for a stationary kernel a monotone function of the input
//          distance, so it is space filling without needing the coordinates),
//       "greedy" (largest posterior variance given the points chosen so far,
//          i.e. the pivots of a pivoted Cholesky of K: information-greedy).
// Throws gpis::Error (Usage) on an unknown rule or m outside [1, n].
InducingSet select_inducing(const CovarianceSource& A, int m, const std::string& rule, std::uint64_t seed);

// K_ii for every observation (noise excluded), through A.block().
Eigen::VectorXd kernel_diagonal(const CovarianceSource& A);

// Partial pivoted Cholesky K ~ L L^T of rank <= k from the diagonal and a column
// oracle (Harbrecht et al. 2012). Stops early when the largest remaining
// diagonal falls below relative_floor * max(diagonal). residual_diagonal is
// diag(K - L L^T) (clamped at 0).
struct PivotedCholesky {
  Eigen::MatrixXd L;                  // n x rank
  std::vector<Eigen::Index> pivots;   // rank
  std::vector<Eigen::VectorXd> columns;  // K(:, pivots[j]) when keep_columns
  Eigen::VectorXd residual_diagonal;
};
PivotedCholesky pivoted_cholesky(const Eigen::VectorXd& diagonal,
                                 const std::function<Eigen::VectorXd(Eigen::Index)>& column, int k,
                                 double relative_floor, bool keep_columns);

}  // namespace gpis::solvers
