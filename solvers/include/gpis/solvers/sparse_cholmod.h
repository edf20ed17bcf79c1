#pragma once
// Sparse back end for compactly supported kernels (issue 3, item 4): A = K + Sigma
// assembled on the pairs within the kernel's support, factorised by CHOLMOD's
// supernodal LL' with a fill-reducing ordering (AMD or METIS); log det A from the
// factor's diagonal; the LML gradient (eq. 6) from the sparse inverse on the
// pattern of L + L^T by the Takahashi recursion (the algorithm of GPstuff's spinv);
// predictive variances by forward solves with L; and incremental updates by
// CHOLMOD row-adds into capacity reserved at compute() time.
//
// CHOLMOD stays behind this header (pimpl): users of gpis_solvers never see it.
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
  Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const override;

  void set_ordering(Ordering ordering) { ordering_ = ordering; }
  // Room for this many observations to be added later by add_observations(): the next
  // compute() factorises A (+) I of size n + capacity, the identity part last in the
  // ordering and invisible to every other call.
  void set_update_capacity(Eigen::Index capacity) { capacity_ = capacity < 0 ? 0 : capacity; }
  Eigen::Index update_capacity_left() const;

  // `updated` is the source with the observations size()..updated.size()-1 appended.
  // Adds them to the factor by one cholmod_rowadd each (a rank-2 modification of the
  // simplicial LDL' factor; the first call converts the supernodal factor). When the
  // reserved capacity is too small it refits by compute() and says so in the message.
  // Returns the summary (seconds: time of this call).
  Summary add_observations(const CovarianceSource& updated, Eigen::Index new_count);

  // Z = A^{-1} on the pattern of L + L^T (the Takahashi recursion), in the original
  // order of the observations: the lower triangle (i >= j) as a size() x size() matrix.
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
  SolverOptions options_;
  Ordering ordering_ = Ordering::AMD;
  Eigen::Index capacity_ = 0;
  Stats stats_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gpis::solvers
