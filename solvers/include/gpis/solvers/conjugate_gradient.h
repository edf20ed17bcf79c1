#pragma once
// Conjugate-gradient back end: batched preconditioned CG on A = K + Sigma, one
// independent recurrence per right-hand side sharing each product A X (the
// "mBCG" of GPyTorch's BBMM, Gardner et al. 2018). A is held explicitly when it
// fits in SolverOptions::max_matrix_gb, else multiplied matrix-free through the
// source (which must then offer persistent_copy()).
//
// Preconditioners: none, Jacobi (diag A), or pivoted Cholesky of rank k,
// P = L_k L_k^T + D with D = Sigma + diag(K - L_k L_k^T), applied by Woodbury.
//
// log det A and the trace term of the LML gradient are estimated from probes b
// with covariance P (Rademacher-scaled for none/Jacobi, Gaussian for pivchol):
//   log det A = log det P + E[ |u|^2 e1^T log(T_u) e1 ]   (stochastic Lanczos
//     quadrature on P^{-1/2} A P^{-1/2}, T_u the Lanczos tridiagonal recovered
//     from the CG coefficients of the probe's solve, |u|^2 = b^T P^{-1} b),
//   tr(A^{-1} dA) = E[ (P^{-1} b)^T dA (A^{-1} b) ]       (Hutchinson),
// each reported with its standard error over the probes. The probes are drawn
// from SolverOptions::seed on every call, so the estimate is a deterministic
// function of the hyperparameters (what a gradient optimiser needs).
//
// Non-convergence within max_iterations sets NO_CONVERGENCE in the summary
// (with iterations and residual in the message); results are then approximate.
#include <memory>
#include <mutex>
#include <random>
#include <vector>

#include "gpis/solvers/solver.h"

namespace gpis::solvers {

class ConjugateGradient final : public Solver {
 public:
  explicit ConjugateGradient(const SolverOptions& options) : options_(options) {}
  std::string name() const override { return "cg"; }
  Summary compute(const CovarianceSource& A) override;
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic(const Eigen::MatrixXd& B) const override;
  double log_determinant() const override;  // stochastic (SLQ); see log_marginal_likelihood for its error
  Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const override;
  LmlEstimate log_marginal_likelihood(const CovarianceSource& A, const Eigen::VectorXd& r,
                                      bool with_gradient) const override;
  Eigen::VectorXd predictive_weights(const Eigen::VectorXd& r) const override;

  // Outcome of one batched solve.
  struct SolveReport {
    Eigen::MatrixXd X;
    int iterations = 0;                 // largest over the columns
    double max_relative_residual = 0;   // true residual |B - A X| / |B|, worst column
    int unconverged = 0;                // columns above the tolerance
    // Per column: CG step lengths alpha_k and ratios beta_k, and b^T P^{-1} b.
    std::vector<std::vector<double>> alphas, betas;
    std::vector<double> rz0;
  };
  SolveReport batched_cg(const Eigen::MatrixXd& B, bool record_lanczos) const;
  Eigen::MatrixXd multiply(const Eigen::MatrixXd& X) const;
  Eigen::MatrixXd precondition(const Eigen::MatrixXd& R) const;
  bool matrix_free() const { return source_ != nullptr; }
  double log_det_preconditioner() const { return log_det_P_; }

 private:
  struct Stochastic {
    double log_det = 0, log_det_se = 0;
    Eigen::MatrixXd probes, precond_probes, solutions;  // b_i, P^{-1} b_i, A^{-1} b_i
  };
  Stochastic estimate_log_det(const Eigen::MatrixXd& extra_rhs, Eigen::MatrixXd* extra_solutions) const;
  Eigen::MatrixXd draw_probes() const;
  void record(const SolveReport& rep, const char* what) const;
  mutable std::mutex record_mutex_;  // const solves may run on several threads (a grasp's lines)
  void require_ready(const char* what) const;

  SolverOptions options_;
  Eigen::MatrixXd A_;  // explicit, full symmetric (empty when matrix-free)
  std::shared_ptr<const CovarianceSource> source_;
  Eigen::VectorXd jacobi_inv_;       // 1 / diag A
  Eigen::MatrixXd L_;                // pivoted-Cholesky factor, n x k
  Eigen::VectorXd D_;                // its diagonal part
  Eigen::MatrixXd woodbury_L_;       // Cholesky of I + L^T D^{-1} L
  double log_det_P_ = 0;
  bool ready_ = false;
};

}  // namespace gpis::solvers
