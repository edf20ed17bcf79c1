#pragma once
// A root of a sparse symmetric positive definite covariance M, for exact Gaussian draws:
// R = P^T L with L L^T = P M P^T (CHOLMOD's supernodal factor, AMD ordering), so R R^T = M and
// R z ~ N(0, M) for z ~ N(0, I). Eigen's value idiom: compute(), info(), multiply().
// The joint prior of a GP's observations and query points is such an M (a compact kernel's
// covariance is sparse); shared posterior shapes draw it (GaussianProcess::sample_joint).
//
// CHOLMOD stays behind this header (pimpl).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <string>

namespace gpis::solvers {

class SparseCovarianceRoot {
 public:
  SparseCovarianceRoot();
  ~SparseCovarianceRoot();
  SparseCovarianceRoot(const SparseCovarianceRoot&) = delete;
  SparseCovarianceRoot& operator=(const SparseCovarianceRoot&) = delete;

  // Factorises M from its lower triangle (rows i >= j; what is above the diagonal is ignored).
  // Returns info(): Success, or NumericalIssue when M is not positive definite (message() says
  // at which column), InvalidInput for a matrix that is not square.
  Eigen::ComputationInfo compute(const Eigen::SparseMatrix<double>& lower);
  // compute's two steps: the ordering and the symbolic factor (factor_entries() is known after
  // it, before the work), then the numbers; factorize again for new values on the same pattern
  // (a jitter ladder: the analysis is kept after a failed factorisation).
  Eigen::ComputationInfo analyzePattern(const Eigen::SparseMatrix<double>& lower);
  Eigen::ComputationInfo factorize(const Eigen::SparseMatrix<double>& lower);
  Eigen::ComputationInfo info() const { return info_; }
  const std::string& message() const { return message_; }
  Eigen::Index size() const { return size_; }

  // R Z for Z with size() rows: each supernode's block by BLAS (dtrmm, dgemm), scattered into
  // its rows. Thread-safe (it reads the factor only): callers may multiply column blocks on
  // several threads, each with BLAS on one thread.
  Eigen::MatrixXd multiply(const Eigen::MatrixXd& Z) const;

  double factor_entries() const;  // stored entries of L over all supernodes (0 before analyzePattern)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Eigen::ComputationInfo info_ = Eigen::InvalidInput;
  std::string message_ = "not computed";
  Eigen::Index size_ = 0, pattern_size_ = 0;
};

}  // namespace gpis::solvers
