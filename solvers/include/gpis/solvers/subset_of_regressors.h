#pragma once
// Subset methods over m chosen training observations u (inducing_selection.h).
//
// sor: the subset-of-regressors model (paper eq. 8) with heteroscedastic noise
//   A_sor = Q + Lambda,  Q = K_fu K_uu^{-1} K_uf,  Lambda = Sigma
// (FITC: Lambda = Sigma + diag(K - Q)). Solves by Woodbury through the m x m
//   S = K_uu + K_uf Lambda^{-1} K_fu,
// log det A_sor = log det S - log det K_uu + sum log Lambda (determinant lemma),
// mean m(q) + K_qu S^{-1} K_uf Lambda^{-1} r (the weights live on u), and the
// predictive variance of SoR (K_qu S^{-1} K_uq), DTC (P - Q_qq + K_qu S^{-1} K_uq)
// or FITC (DTC's form with FITC's Lambda). The LML and its analytic gradient are
// those of the approximate model. O(n m^2) time, O(n m) memory.
//
// sod: subset of data, the exact GP on the active set u alone (weights on u).
#include <vector>

#include "gpis/solvers/solver.h"

namespace gpis::solvers {

class SubsetOfRegressors final : public Solver {
 public:
  explicit SubsetOfRegressors(const SolverOptions& options) : options_(options) {}
  std::string name() const override { return "sor"; }
  Summary compute(const CovarianceSource& A) override;
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic(const Eigen::MatrixXd& B) const override;
  double log_determinant() const override;
  Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const override;

  LmlEstimate log_marginal_likelihood(const CovarianceSource& A, const Eigen::VectorXd& r,
                                      bool with_gradient) const override;
  Eigen::VectorXd predictive_weights(const Eigen::VectorXd& r) const override;
  Eigen::MatrixXd predictive_covariance_blocks(const Eigen::MatrixXd& C, const Eigen::MatrixXd& P,
                                               int block) const override;
  Eigen::MatrixXd predictive_covariance(const Eigen::MatrixXd& C, const Eigen::MatrixXd& P) const override;

  const std::vector<Eigen::Index>& inducing() const { return u_; }
  // The diagonal Lambda of the approximate model (Sigma, or FITC's corrected one).
  const Eigen::VectorXd& lambda() const { return lambda_; }

 private:
  void require_fit(const char* what) const;
  Eigen::MatrixXd gather_rows(const Eigen::MatrixXd& C) const;
  SolverOptions options_;
  std::vector<Eigen::Index> u_;
  Eigen::MatrixXd Kfu_;          // n x m
  Eigen::MatrixXd Luu_, LS_;     // lower Cholesky factors of K_uu (+ jitter) and S
  Eigen::VectorXd lambda_;
  double log_det_ = 0;
  bool fitc_ = false, sor_variance_ = false, fitted_ = false;
};

class SubsetOfData final : public Solver {
 public:
  explicit SubsetOfData(const SolverOptions& options) : options_(options) {}
  std::string name() const override { return "sod"; }
  Summary compute(const CovarianceSource& A) override;
  // The model ignores the observations outside u: solve(B) = scatter_u(A_uu^{-1} B_u).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic(const Eigen::MatrixXd& B) const override;
  double log_determinant() const override;
  Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const override;
  LmlEstimate log_marginal_likelihood(const CovarianceSource& A, const Eigen::VectorXd& r,
                                      bool with_gradient) const override;

  const std::vector<Eigen::Index>& active() const { return u_; }

 private:
  void require_fit(const char* what) const;
  SolverOptions options_;
  std::vector<Eigen::Index> u_;
  Eigen::MatrixXd L_;  // lower Cholesky of A_uu = K_uu + Sigma_u (+ jitter)
  bool fitted_ = false;
};

}  // namespace gpis::solvers
