#pragma once
// The training back-end boundary: one small virtual interface, a factory by
// name, a termination status with a message, and a summary (after Ceres'
// LinearSolver / SparseCholesky). A back end sees the covariance of the
// training observations only through CovarianceSource, so it knows nothing of
// kernels or data layout.
//
// Value idiom (after Eigen's decompositions): compute(A), summary(), solve(b).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace gpis::solvers {

enum class TerminationType {
  SUCCESS,         // the factorisation or solve met its tolerance
  NO_CONVERGENCE,  // an iterative method ran out of budget; results are approximate
  FAILURE,         // numerical failure the caller may fix (not PD after the allowed jitter)
  FATAL_ERROR,     // a bad request (sizes, options) or an internal error
};
const char* to_string(TerminationType t);

struct Summary {
  TerminationType termination = TerminationType::FATAL_ERROR;
  std::string message;
  int iterations = 0;           // iterative back ends; 1 for a direct factorisation
  double residual = 0.0;        // relative residual where it applies
  double jitter = 0.0;          // diagonal jitter actually added (absolute)
  int jitter_attempts = 0;      // how many escalation steps were taken
  double seconds = 0.0;         // wall time of compute()
  std::size_t peak_memory_bytes = 0;  // peak resident set of the process after compute()
  bool ok() const { return termination == TerminationType::SUCCESS; }
};

// The matrix A = K + Sigma of the training observations, as a back end may ask for it.
class CovarianceSource {
 public:
  virtual ~CovarianceSource() = default;
  virtual Eigen::Index size() const = 0;
  // Number of hyperparameters that A depends on (kernel, then noise if learned).
  virtual int num_params() const = 0;
  // Lower triangle of A, noise on the diagonal included; the upper part is unspecified.
  virtual void assemble_lower(Eigen::MatrixXd& A) const = 0;
  // Y = A X (matrix-free back ends).
  virtual void multiply(const Eigen::MatrixXd& X, Eigen::MatrixXd& Y) const = 0;
  // A(rows, cols) without the noise (subset methods).
  virtual Eigen::MatrixXd block(const std::vector<Eigen::Index>& rows,
                                const std::vector<Eigen::Index>& cols) const = 0;
  // Diagonal of the noise covariance Sigma.
  virtual Eigen::VectorXd noise_diagonal() const = 0;
  // g_p = sum_ij W_ij dA_ij/dtheta_p for symmetric W (only its lower triangle is read).
  virtual Eigen::VectorXd contract_param_gradient(const Eigen::MatrixXd& W) const = 0;

  // ---- sparse back ends (compactly supported kernels, issue 3). A source whose
  // covariance vanishes beyond a support radius says so and assembles only the
  // pairs within it. The defaults go through the dense calls above, so every source
  // works at dense cost; a sparse back end checks has_compact_support() first.
  virtual bool has_compact_support() const { return false; }
  // Lower triangle of A (diagonal and noise included) in compressed columns, rows sorted.
  virtual void assemble_sparse_lower(Eigen::SparseMatrix<double>& A) const {
    Eigen::MatrixXd dense;
    assemble_lower(dense);
    dense.triangularView<Eigen::StrictlyUpper>().setZero();
    A = dense.sparseView();
    A.makeCompressed();
  }
  // Columns first..N-1 of A with every row (both triangles, noise on the diagonal),
  // N x (N - first): what an incremental update needs when observations first.. are new.
  virtual void assemble_sparse_columns(Eigen::Index first, Eigen::SparseMatrix<double>& C) const {
    Eigen::MatrixXd dense;
    assemble_lower(dense);
    const Eigen::MatrixXd full = dense.selfadjointView<Eigen::Lower>();
    C = full.rightCols(size() - first).sparseView();
    C.makeCompressed();
  }
  // g_p = sum over the stored entries (i >= j) of the lower-triangular W of
  // W_ij dA_ij/dtheta_p, off-diagonal entries counted twice (W stands for a symmetric matrix).
  virtual Eigen::VectorXd contract_param_gradient_sparse(const Eigen::SparseMatrix<double>& W) const {
    Eigen::MatrixXd dense = Eigen::MatrixXd(W);
    dense.triangularView<Eigen::StrictlyUpper>().setZero();
    return contract_param_gradient(dense);
  }

  // ---- optional, with defaults built on the above (override for speed or where stated)
  // g_p = sum_i w_i dSigma_ii/dtheta_p. The default (zero) is right when the noise
  // depends on no hyperparameter; a source that learns the noise must override it.
  virtual Eigen::VectorXd contract_noise_gradient(const Eigen::VectorXd& w) const;
  // g_p = sum_{i,a} M(i,a) dK(i, cols[a])/dtheta_p, K without the noise, M of size
  // size() x cols.size() (subset methods). The default forms a dense size() x size() W.
  virtual Eigen::VectorXd contract_kernel_gradient_cross(const std::vector<Eigen::Index>& cols,
                                                         const Eigen::MatrixXd& M) const;
  // g_p = sum_i w_i dK_ii/dtheta_p (noise excluded). The default forms a dense diagonal W.
  virtual Eigen::VectorXd contract_kernel_gradient_diagonal(const Eigen::VectorXd& w) const;
  // A copy that stays valid after this object is gone (as long as the data it reads
  // do), so an iterative back end can multiply after compute(); null when the source
  // cannot be kept (then back ends that need it assemble A or refuse).
  virtual std::shared_ptr<const CovarianceSource> persistent_copy() const { return nullptr; }
};

struct SolverOptions {
  std::string type = "dense";   // see Registry(): dense (more back ends register by name)
  // Jitter escalation: when A is not positive definite, add eps * mean(diag A),
  // eps = jitter_initial, x10 per attempt, up to jitter_max. Each step is reported.
  double jitter_initial = 1e-10;
  double jitter_max = 1e-6;
  int threads = 0;              // 0: leave BLAS threading as it is
  // Iterative back ends.
  double tolerance = 1e-8;       // cg: relative residual ||b - A x|| / ||b|| per right-hand side
  int max_iterations = 1000;
  // Conjugate gradient (cg).
  std::string preconditioner = "pivchol";  // none | jacobi | pivchol
  int preconditioner_rank = 100;           // k of the pivoted-Cholesky preconditioner
  int probe_vectors = 16;                  // probes for the log det (SLQ) and trace (Hutchinson) estimates
  int lanczos_steps = 100;                 // Lanczos steps kept per probe for the quadrature
  double max_matrix_gb = 4.0;              // explicit A when it fits in this, else matrix-free products
  // Subset methods (sor, sod).
  int inducing = 1000;                     // m: inducing points (sor) or active-set size (sod)
  std::string selection = "farthest";      // random | farthest | greedy
  std::string variance = "dtc";            // sor | dtc | fitc (sor back end)
  std::uint64_t seed = 1;                  // random selection and cg probes
  // Compact kernel with CHOLMOD (sparse): fill-reducing ordering amd | metis | auto
  // (auto: CHOLMOD's choice, AMD and METIS when AMD fills badly).
  std::string ordering = "amd";
  // sparse: observations add_observations() may append to the factor as a border
  // before the next one refits (the border costs ~8 bytes x its rows x this at most).
  int update_capacity = 1000;
  // sparse: right-hand sides whose forward solve on their reach (the supernodes on the paths
  // from their nonzeros to the root) touches at most this share of the factor's entries per
  // column are solved there; the others through CHOLMOD's dense supernodal solve (0: never the
  // reach, 1: always). Results agree to round-off either way. The reach path reads the factor
  // for few right-hand sides at a time and is bound by memory: at share 0.38 it was 1.5x faster
  // than the dense solve on one thread and 1.3x slower with two ranking workers
  // (docs/benchmarks.md, session 19), so the default stays below.
  double reach_share_max = 0.2;
};

class Solver {
 public:
  virtual ~Solver() = default;
  // Throws gpis::Error (Usage) naming the option when the type is unknown.
  static std::unique_ptr<Solver> Create(const SolverOptions& options);

  virtual std::string name() const = 0;
  // Factorise A. Returns (and keeps) the summary; on anything but SUCCESS the
  // other calls are invalid unless the summary says otherwise.
  virtual Summary compute(const CovarianceSource& A) = 0;
  // `updated` is the source of compute() with new_count observations appended. Back ends
  // with an incremental update override this (sparse: a bordered factor); the default
  // refits by compute(updated) and says so in the message.
  virtual Summary add_observations(const CovarianceSource& updated, Eigen::Index new_count);
  const Summary& summary() const { return summary_; }
  Eigen::Index size() const { return size_; }
  // A stop hook that compute() polls between its stages (dense: every tile of a blocked
  // factorisation above DenseCholesky::kUntiledCholeskyMax; cg: every iteration, solves included;
  // sor: every block of rows; sparse: between assembly, analysis and factorisation), and so does
  // add_observations() where it refits through compute() (not sparse's bordered update). When it
  // returns true they throw gpis::Cancelled and the back end is left unfactorised. Empty (the
  // default): never polled.
  void set_cancelled(std::function<bool()> hook) { cancelled_ = std::move(hook); }

  // A^{-1} B for one or many right-hand sides (approximate back ends: their A).
  virtual Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const = 0;
  // B^T A^{-1} B, symmetric.
  virtual Eigen::MatrixXd inverse_quadratic(const Eigen::MatrixXd& B) const = 0;
  // Diagonal blocks of B^T A^{-1} B: for consecutive groups of `block` columns,
  // the block x block Gram of each group, stacked side by side (block x cols).
  // The default solves; back ends may do better (dense: one triangular solve).
  virtual Eigen::MatrixXd inverse_quadratic_blocks(const Eigen::MatrixXd& B, int block) const;
  // log det A.
  virtual double log_determinant() const = 0;
  // Gradient of the log marginal likelihood
  //   d/dtheta_p [-1/2 r^T A^{-1} r - 1/2 log det A] = 1/2 tr((alpha alpha^T - A^{-1}) dA/dtheta_p)
  // for alpha = A^{-1} r (eq. 6).
  virtual Eigen::VectorXd lml_gradient(const CovarianceSource& A, const Eigen::VectorXd& alpha) const = 0;

  // ---- what the GP model asks; defaults are the exact formulas on top of the above.
  // Back ends that approximate the model (subset of regressors, subset of data) or
  // estimate stochastically (CG) override these.

  // log p(r) = -1/2 r^T A^{-1} r - 1/2 log det A - N/2 log 2 pi, with an optional
  // gradient, and standard errors where the back end estimates (0 when exact).
  struct LmlEstimate {
    double value = 0;
    double standard_error = 0;
    Eigen::VectorXd gradient;
    Eigen::VectorXd gradient_standard_error;
  };
  virtual LmlEstimate log_marginal_likelihood(const CovarianceSource& A, const Eigen::VectorXd& r,
                                              bool with_gradient) const;
  // Weights w with posterior mean m(q) + C^T w, where C (N x q) is the exact prior
  // cross-covariance of the observations with the queries (eq. 3: w = A^{-1} r).
  virtual Eigen::VectorXd predictive_weights(const Eigen::VectorXd& r) const { return solve(r); }
  // Posterior covariance blocks for consecutive groups of `block` query columns of C,
  // given their prior blocks P (block x cols, same layout): P - blocks(C^T A^{-1} C) (eq. 4).
  virtual Eigen::MatrixXd predictive_covariance_blocks(const Eigen::MatrixXd& C, const Eigen::MatrixXd& P,
                                                       int block) const {
    return P - inverse_quadratic_blocks(C, block);
  }
  // The same for a sparse C (a compact kernel's cross covariance). The default
  // densifies C; the sparse back end solves on the reach of its nonzeros.
  virtual Eigen::MatrixXd predictive_covariance_blocks_sparse(const Eigen::SparseMatrix<double>& C,
                                                              const Eigen::MatrixXd& P, int block) const {
    return predictive_covariance_blocks(Eigen::MatrixXd(C), P, block);
  }
  // Full posterior covariance of the queries: P - C^T A^{-1} C.
  virtual Eigen::MatrixXd predictive_covariance(const Eigen::MatrixXd& C, const Eigen::MatrixXd& P) const {
    return P - inverse_quadratic(C);
  }
  // The same for a sparse C. The default densifies C; the sparse back end solves on the reach of
  // its nonzeros and multiplies only the rows the reach touches.
  virtual Eigen::MatrixXd predictive_covariance_sparse(const Eigen::SparseMatrix<double>& C,
                                                       const Eigen::MatrixXd& P) const {
    return predictive_covariance(Eigen::MatrixXd(C), P);
  }
  // Whitened columns: V with C^T A^{-1} C = V^T V (one column of V per column of C), so that a
  // caller that keeps them gets the covariances of any of its queries by products, without
  // solving again. False (V untouched) where the back end has no such factor; the sparse back
  // end whitens (V = D^{-1/2} L^{-1} P C with its border).
  virtual bool whiten(const Eigen::SparseMatrix<double>& C, Eigen::MatrixXd& V) const {
    (void)C;
    (void)V;
    return false;
  }

 protected:
  // Throws gpis::Cancelled ("<stage>: cancelled") when the stop hook says so.
  void poll_cancelled(const char* stage) const;
  bool has_cancel_hook() const { return static_cast<bool>(cancelled_); }

  // mutable: iterative back ends record iterations and residuals of const solves.
  mutable Summary summary_;
  Eigen::Index size_ = 0;

 private:
  std::function<bool()> cancelled_;
};

// The one place back ends are registered: name -> factory.
struct SolverRegistration {
  std::string name;
  std::string description;
  std::function<std::unique_ptr<Solver>(const SolverOptions&)> create;
};
const std::vector<SolverRegistration>& Registry();
std::vector<std::string> SolverNames();

// Peak resident set size of this process in bytes (VmHWM), 0 if unknown.
std::size_t peak_memory_bytes();
// MemAvailable from /proc/meminfo in bytes (0 if unknown).
std::size_t available_memory_bytes();
// The estimate-first memory check every back end makes before it allocates: when
// `bytes` (what `what` needs) exceeds what the machine has available, sets s to
// FAILURE with both numbers and returns true (the caller refuses).
bool refuse_memory(double bytes, const std::string& what, Summary& s);
// Asks the kernel to back [p, p + bytes) with transparent huge pages before it is first
// written (Linux with THP in "madvise" or "always" mode; otherwise a no-op). On the
// benchmark VM a 4 KB page fault costs ~3 us: a 3.2 GB matrix's first touch ~2.4 s in
// 4 KB pages. Only the 2 MB-aligned interior is advised.
void advise_huge_pages(void* p, std::size_t bytes);

}  // namespace gpis::solvers
