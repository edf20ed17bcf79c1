#pragma once
// Dense Cholesky back end: A = L L^T by LAPACK dpotrf, with reported jitter
// escalation when A is not numerically positive definite.
#include "gpis/solvers/solver.h"

namespace gpis::solvers {

class DenseCholesky final : public Solver {
 public:
  // With a stop hook set (Solver::set_cancelled), matrices larger than this are factorised in
  // tiles of kCholeskyTile columns and the hook is polled between them; otherwise one dpotrf.
  static constexpr int kUntiledCholeskyMax = 4096;
  static constexpr int kCholeskyTile = 512;

  explicit DenseCholesky(const SolverOptions& options) : options_(options) {}
  std::string name() const override { return "dense"; }
  Summary compute(const CovarianceSource& A) override;
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic_blocks(const Eigen::MatrixXd& B, int block) const override;
  double log_determinant() const override;
  Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const override;

  // L^{-1} B (whitening).
  Eigen::MatrixXd whiten(const Eigen::MatrixXd& B) const;
  bool whiten(const Eigen::SparseMatrix<double>& C, Eigen::MatrixXd& V) const override {
    V = whiten(Eigen::MatrixXd(C));
    return true;
  }
  // Lower Cholesky factor (upper part unspecified).
  const Eigen::MatrixXd& factor() const { return L_; }

 private:
  void require_factor(const char* what) const;
  SolverOptions options_;
  Eigen::MatrixXd L_;
  bool factorised_ = false;
};

}  // namespace gpis::solvers
