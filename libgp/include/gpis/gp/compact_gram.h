#pragma once
// Sparse covariance of value observations for compactly supported kernels
// (Wendland, paper Sec. III.B; issue 3): k(x, y) = 0 beyond the kernel's support
// radius, so only the pairs found by a radius search (a k-d tree, nanoflann) are
// evaluated and stored. Assembly and the gradient contraction are multi-threaded
// (OpenMP) with per-column results combined in order, so they are deterministic.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>

#include "gpis/gp/kernel.h"

namespace gpis::gp {

// A k-d tree over the columns of a dim x n matrix (nanoflann), built once for many radius
// searches: a model's predictions search its observations with one index instead of building a
// tree per call (the trees of 24,110 observations took 6-9 % of a one-view ranking's time,
// docs/benchmarks.md, session 22). It keeps its own copy of the points.
class PointIndex {
 public:
  explicit PointIndex(Points X);
  ~PointIndex();
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;
  const Points& points() const { return X_; }
  struct Tree;
  const Tree& tree() const { return *tree_; }

 private:
  Points X_;
  std::unique_ptr<Tree> tree_;
};

// Lower triangle (rows i >= j, rows sorted) of K(X, X) + diag(noise); exact zeros
// off the diagonal are not stored. Throws gpis::Error (Usage) when the kernel has
// no finite support.
Eigen::SparseMatrix<double> compact_gram_lower(const Kernel& kernel, const Points& X,
                                               const Eigen::VectorXd& noise);

// Columns first..n-1 of K(X, X) + diag(noise) with every row: n x (n - first).
Eigen::SparseMatrix<double> compact_gram_columns(const Kernel& kernel, const Points& X,
                                                 const Eigen::VectorXd& noise, Eigen::Index first);

// K(X, Q): n x q, the pairs within the support (rows sorted).
Eigen::SparseMatrix<double> compact_cross_gram(const Kernel& kernel, const Points& X, const Points& Q);
Eigen::SparseMatrix<double> compact_cross_gram(const Kernel& kernel, const PointIndex& X, const Points& Q);

// The joint cross covariance of values and gradients at Q, n x (q + d q) in JointPrediction's
// column order: column t is k(x_i, q_t), column q + t d + b is dk(x_i, q_t)/dq_b.
Eigen::SparseMatrix<double> compact_cross_gram_joint(const Kernel& kernel, const Points& X, const Points& Q);
Eigen::SparseMatrix<double> compact_cross_gram_joint(const Kernel& kernel, const PointIndex& X, const Points& Q);

// The lower triangle of the joint prior covariance of the observations and the queries that a
// pathwise posterior draw needs (GaussianProcess::sample_joint): rows and columns 0..n-1 are
// K(X, X) + diag(noise) (the observations' A), then Q's entries in JointPrediction's order with
// gradients_from: f at every column of Q, then grad f at the columns gradients_from.. (point
// t's component b at q + (t - gradients_from) dim + b). Pairs beyond the support are not stored;
// every diagonal entry is, first in its column.
Eigen::SparseMatrix<double> compact_joint_prior_lower(const Kernel& kernel, const PointIndex& X, const Eigen::VectorXd& noise,
                                                      const Points& Q, Eigen::Index gradients_from);

// g_p = sum over the stored entries (i >= j) of the lower-triangular W of
// W_ij dk(x_i, x_j)/dtheta_p, off-diagonal entries twice: tr(W dK/dtheta_p) for the
// symmetric W that W's lower triangle stands for (the LML gradient, eq. 6).
Eigen::VectorXd compact_contract_param_gradient(const Kernel& kernel, const Points& X,
                                                const Eigen::SparseMatrix<double>& W);

}  // namespace gpis::gp
