#pragma once
// Sparse back end for compactly supported kernels (issue 3, item 4): A = K + Sigma
// assembled on the pairs within the kernel's support, factorised by CHOLMOD's
// supernodal LL' with a fill-reducing ordering (AMD or METIS); log det A from the
// factor's diagonal; the LML gradient (eq. 6) from the sparse inverse on the
// pattern of L + L^T by the Takahashi recursion (the algorithm of GPstuff's spinv);
// predictive variances by forward solves with L; and incremental updates, either by a
// bordered block Cholesky that keeps the supernodal factor or by CHOLMOD row-adds.
//
// CHOLMOD stays behind this header (pimpl): users of gpis_solvers never see it.
#include <chrono>
#include <memory>

#include "gpis/solvers/solver.h"

namespace gpis::solvers {

class SparseCholmod final : public Solver {
 public:
  // Automatic: CHOLMOD's default (AMD, METIS if AMD fills badly). SolverOptions::ordering
  // sets it by name; set_ordering() overrides.
  enum class Ordering { Automatic, AMD, METIS };

  explicit SparseCholmod(const SolverOptions& options);
  ~SparseCholmod() override;
  SparseCholmod(const SparseCholmod&) = delete;
  SparseCholmod& operator=(const SparseCholmod&) = delete;

  std::string name() const override { return "sparse"; }
  Summary compute(const CovarianceSource& A) override;
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic(const Eigen::MatrixXd& B) const override;
  Eigen::MatrixXd inverse_quadratic_blocks(const Eigen::MatrixXd& B, int block) const override;
  double log_determinant() const override;
  Eigen::MatrixXd predictive_covariance_sparse(const Eigen::SparseMatrix<double>& C,
                                               const Eigen::MatrixXd& P) const override;
  Eigen::MatrixXd predictive_covariance_blocks_sparse(const Eigen::SparseMatrix<double>& C, const Eigen::MatrixXd& P,
                                                      int block) const override;
  Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const override;
  bool whiten(const Eigen::SparseMatrix<double>& C, Eigen::MatrixXd& V) const override;

  void set_ordering(Ordering ordering) { ordering_ = ordering; }

  // How add_observations() brings new observations into the factorisation.
  //  Bordered (default): block Cholesky. The supernodal factor L of the first n
  //    observations is kept; the k new ones get the border W = L^{-1} P A_12 (one
  //    forward solve with k right-hand sides) and the dense Cholesky factor of their
  //    Schur complement A_22 - W^T W. Every solve, log det, quadratic form and the
  //    Takahashi gradient then go through [L 0; W^T L_S].
  //  RowAdd: one cholmod_rowadd per observation on the simplicial LDL' form of the
  //    factor (the first call converts it), into identity rows reserved at compute().
  enum class UpdateMethod { Bordered, RowAdd };
  // Room for this many observations to be added later by add_observations() before it
  // refits instead (Bordered: the border holds n x capacity doubles at most; RowAdd:
  // the next compute() factorises A (+) I of size n + capacity, the identity part last
  // in the ordering and invisible to every other call).
  void set_update_capacity(Eigen::Index capacity, UpdateMethod method = UpdateMethod::Bordered) {
    capacity_ = capacity < 0 ? 0 : capacity;
    update_method_ = method;
  }
  Eigen::Index update_capacity_left() const;

  // `updated` is the source with the observations size()..updated.size()-1 appended.
  // Adds them by the UpdateMethod chosen with set_update_capacity(). When the capacity
  // is too small it refits by compute() and says so in the message. A bordered update
  // that finds the enlarged covariance not positive definite fails and leaves the
  // factorisation as it was. Returns the summary (seconds: time of this call).
  Summary add_observations(const CovarianceSource& updated, Eigen::Index new_count) override;

  // Z = A^{-1} on the pattern of L + L^T (the Takahashi recursion), in the original
  // order of the observations: the lower triangle (i >= j) as a size() x size() matrix.
  // After a bordered update: on the kept factor's pattern, plus the pattern of A in the
  // added rows and columns.
  Eigen::SparseMatrix<double> selected_inverse() const;

  // Facts about the last factorisation (zero before one).
  struct Stats {
    double nnz_A = 0;      // stored entries of the lower triangle of A
    double nnz_L = 0;      // entries of the factor (CHOLMOD's lnz)
    double flops = 0;      // factorisation flop count (CHOLMOD's fl)
    double factor_bytes = 0;
    double analyse_seconds = 0, factorise_seconds = 0, assemble_seconds = 0;
    std::string ordering;
  };
  const Stats& stats() const { return stats_; }

 private:
  struct Impl;
  void require_factor(const char* what) const;
  Summary add_bordered(Eigen::SparseMatrix<double> C, std::chrono::steady_clock::time_point start);
  SolverOptions options_;
  Ordering ordering_ = Ordering::AMD;
  Eigen::Index capacity_ = 0;
  UpdateMethod update_method_ = UpdateMethod::Bordered;
  Stats stats_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gpis::solvers
