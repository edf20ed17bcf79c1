#include "gpis/solvers/conjugate_gradient.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <sstream>

#include "gpis/error.h"
#include "gpis/solvers/inducing_selection.h"
#include "solver_common.h"

extern "C" {
void dsymv_(const char* uplo, const int* n, const double* alpha, const double* a, const int* lda, const double* x,
            const int* incx, const double* beta, double* y, const int* incy);
void dsymm_(const char* side, const char* uplo, const int* m, const int* n, const double* alpha, const double* a,
            const int* lda, const double* b, const int* ldb, const double* beta, double* c, const int* ldc);
}

namespace gpis::solvers {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

using detail::seconds_since;

namespace {
// Mean and standard error of the mean of samples.
std::pair<double, double> mean_and_se(const VectorXd& x) {
  const double mean = x.mean();
  if (x.size() < 2) return {mean, INFINITY};
  const double var = (x.array() - mean).square().sum() / static_cast<double>(x.size() - 1);
  return {mean, std::sqrt(var / static_cast<double>(x.size()))};
}

// e1^T log(T) e1 for the Lanczos tridiagonal T recovered from CG (Saad, Sec. 6.7.3):
//   T_00 = 1/a_0,  T_kk = 1/a_k + b_{k-1}/a_{k-1},  T_{k,k+1} = sqrt(b_k)/a_k.
double lanczos_log_quadrature(const std::vector<double>& a, const std::vector<double>& b, int max_steps) {
  const Index K = std::min<Index>(static_cast<Index>(a.size()), max_steps);
  if (K == 0) return 0;
  MatrixXd T = MatrixXd::Zero(K, K);
  for (Index k = 0; k < K; ++k) {
    const size_t ks = static_cast<size_t>(k);
    T(k, k) = 1 / a[ks] + (k > 0 ? b[ks - 1] / a[ks - 1] : 0.0);
    if (k + 1 < K) T(k, k + 1) = T(k + 1, k) = std::sqrt(b[ks]) / a[ks];
  }
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(T);
  const VectorXd theta = eig.eigenvalues().cwiseMax(1e-300);
  return (eig.eigenvectors().row(0).transpose().array().square() * theta.array().log()).sum();
}
}  // namespace

Summary ConjugateGradient::compute(const CovarianceSource& A) {
  const auto start = std::chrono::steady_clock::now();
  ready_ = false;
  summary_ = Summary{};
  A_.resize(0, 0);
  source_.reset();
  L_.resize(0, 0);
  size_ = A.size();
  const Index n = size_;
  auto fatal = [&](const std::string& msg) {
    summary_.termination = TerminationType::FATAL_ERROR;
    summary_.message = "cg: " + msg;
    return summary_;
  };
  if (n == 0) return fatal("no observations");
  if (!(options_.tolerance > 0)) return fatal("--cg-tol must be positive");
  if (options_.max_iterations < 1) return fatal("--cg-max-iter must be at least 1");
  if (options_.probe_vectors < 2) return fatal("probe_vectors must be at least 2 (standard errors need two)");
  const std::string& pc = options_.preconditioner;
  if (pc != "none" && pc != "jacobi" && pc != "pivchol")
    return fatal("--preconditioner must be none, jacobi or pivchol (got '" + pc + "')");

  const double working = 8.0 * static_cast<double>(n) *
                         (6.0 * std::max(1, options_.probe_vectors + 1) +
                          (pc == "pivchol" ? static_cast<double>(options_.preconditioner_rank) : 0.0));
  if (refuse_memory(working, "cg: the preconditioner and the block of right-hand sides", summary_)) return summary_;
  const double bytes = 8.0 * static_cast<double>(n) * static_cast<double>(n);
  const VectorXd noise = A.noise_diagonal();
  VectorXd diagA;
  const double available = static_cast<double>(available_memory_bytes());
  if (bytes <= options_.max_matrix_gb * 1e9 && (available <= 0 || bytes + working < 0.8 * available)) {
    // The lower triangle only: products read it through dsymv/dsymm (half the memory
    // traffic of a general product, and no transposition pass).
    A_.resize(n, n);
    advise_huge_pages(A_.data(), static_cast<std::size_t>(bytes));
    A.assemble_lower(A_);
    poll_cancelled("cg back end");
    diagA = A_.diagonal();
  } else {
    source_ = A.persistent_copy();
    if (!source_) {
      std::ostringstream msg;
      msg << "A needs " << bytes / 1e9 << " GB (> max_matrix_gb = " << options_.max_matrix_gb
          << ") and the covariance source offers no matrix-free product";
      return fatal(msg.str());
    }
    diagA = kernel_diagonal(A) + noise;
  }
  if (!diagA.allFinite() || (diagA.array() <= 0).any()) {
    summary_.termination = TerminationType::FAILURE;
    summary_.message = "cg: covariance diagonal is not positive and finite (check noise and hyperparameters)";
    return summary_;
  }
  log_det_P_ = 0;
  if (pc == "jacobi") {
    jacobi_inv_ = diagA.cwiseInverse();
    log_det_P_ = diagA.array().log().sum();
  } else if (pc == "pivchol") {
    std::vector<Index> all(static_cast<size_t>(n));
    std::iota(all.begin(), all.end(), Index{0});
    // Kernel columns from the source (an explicit A_ holds only its lower triangle).
    auto column = [&](Index p) -> VectorXd { return A.block(all, {p}); };
    PivotedCholesky pchol = pivoted_cholesky(diagA - noise, column, options_.preconditioner_rank, 1e-12, false);
    L_ = std::move(pchol.L);
    D_ = noise + pchol.residual_diagonal;
    if ((D_.array() <= 0).any()) return fatal("pivoted-Cholesky preconditioner needs positive noise variances");
    MatrixXd C = MatrixXd::Identity(L_.cols(), L_.cols());
    C.noalias() += L_.transpose() * D_.cwiseInverse().asDiagonal() * L_;
    Eigen::LLT<MatrixXd> llt(C);
    if (llt.info() != Eigen::Success) return fatal("preconditioner capacitance matrix is not positive definite");
    woodbury_L_ = llt.matrixL();
    log_det_P_ = 2 * woodbury_L_.diagonal().array().log().sum() + D_.array().log().sum();
  }
  ready_ = true;
  summary_.termination = TerminationType::SUCCESS;
  std::ostringstream msg;
  msg << "cg on n = " << n << " (" << (source_ ? "matrix-free" : "explicit matrix") << ", preconditioner " << pc;
  if (pc == "pivchol") msg << " rank " << L_.cols();
  msg << ", tolerance " << options_.tolerance << ")";
  summary_.message = msg.str();
  summary_.iterations = 0;
  summary_.seconds = seconds_since(start);
  summary_.peak_memory_bytes = peak_memory_bytes();
  return summary_;
}

void ConjugateGradient::require_ready(const char* what) const {
  detail::require_computed(ready_, "cg", what);
}

MatrixXd ConjugateGradient::multiply(const MatrixXd& X) const {
  MatrixXd Y(X.rows(), X.cols());
  if (source_) {
    source_->multiply(X, Y);
    return Y;
  }
  // OpenBLAS: threaded for large n, single-threaded for small (Eigen's OpenMP GEMM
  // spins badly on a loaded machine for the many small products of a CG run).
  const int n = static_cast<int>(A_.rows()), k = static_cast<int>(X.cols()), one_i = 1;
  const double one = 1.0, zero = 0.0;
  if (k == 1) dsymv_("L", &n, &one, A_.data(), &n, X.data(), &one_i, &zero, Y.data(), &one_i);
  else if (k > 1) dsymm_("L", "L", &n, &k, &one, A_.data(), &n, X.data(), &n, &zero, Y.data(), &n);
  return Y;
}

MatrixXd ConjugateGradient::precondition(const MatrixXd& R) const {
  if (options_.preconditioner == "jacobi") return jacobi_inv_.asDiagonal() * R;
  if (options_.preconditioner == "pivchol") {
    // Woodbury: P^{-1} = D^{-1} - D^{-1} L (I + L^T D^{-1} L)^{-1} L^T D^{-1}.
    const MatrixXd DR = D_.cwiseInverse().asDiagonal() * R;
    if (L_.cols() == 0) return DR;
    MatrixXd T = L_.transpose() * DR;
    woodbury_L_.triangularView<Eigen::Lower>().solveInPlace(T);
    woodbury_L_.transpose().triangularView<Eigen::Upper>().solveInPlace(T);
    return DR - D_.cwiseInverse().asDiagonal() * (L_ * T);
  }
  return R;
}

ConjugateGradient::SolveReport ConjugateGradient::batched_cg(const MatrixXd& B, bool record_lanczos) const {
  require_ready("solve");
  if (B.rows() != size_) throw usage_error("cg back end: right-hand side has the wrong number of rows");
  const Index n = size_, k = B.cols();
  SolveReport rep;
  rep.X = MatrixXd::Zero(n, k);
  if (record_lanczos) {
    rep.alphas.resize(static_cast<size_t>(k));
    rep.betas.resize(static_cast<size_t>(k));
  }
  if (k == 0) return rep;
  const VectorXd bnorm = B.colwise().norm();
  MatrixXd R = B, Z = precondition(R), P = Z;
  VectorXd rz = (R.cwiseProduct(Z)).colwise().sum();
  rep.rz0.assign(rz.data(), rz.data() + k);
  std::vector<Index> active;
  auto converged = [&](Index j) { return R.col(j).norm() <= options_.tolerance * bnorm[j]; };
  for (Index j = 0; j < k; ++j)
    if (bnorm[j] > 0 && !converged(j)) active.push_back(j);
  int it = 0;
  for (; it < options_.max_iterations && !active.empty(); ++it) {
    poll_cancelled("cg back end");
    const Index na = static_cast<Index>(active.size());
    MatrixXd Pa(n, na);
    for (Index a = 0; a < na; ++a) Pa.col(a) = P.col(active[static_cast<size_t>(a)]);
    const MatrixXd APa = multiply(Pa);
    MatrixXd Ra(n, na);
    for (Index a = 0; a < na; ++a) {
      const Index j = active[static_cast<size_t>(a)];
      const double pAp = Pa.col(a).dot(APa.col(a));
      const double alpha = rz[j] / pAp;
      rep.X.col(j) += alpha * Pa.col(a);
      R.col(j) -= alpha * APa.col(a);
      Ra.col(a) = R.col(j);
      if (record_lanczos) rep.alphas[static_cast<size_t>(j)].push_back(alpha);
    }
    const MatrixXd Za = precondition(Ra);
    std::vector<Index> still;
    for (Index a = 0; a < na; ++a) {
      const Index j = active[static_cast<size_t>(a)];
      const double rz_new = Ra.col(a).dot(Za.col(a));
      const double beta = rz_new / rz[j];
      rz[j] = rz_new;
      P.col(j) = Za.col(a) + beta * P.col(j);
      if (record_lanczos) rep.betas[static_cast<size_t>(j)].push_back(beta);
      if (!converged(j) && std::isfinite(rz_new) && rz_new > 0) still.push_back(j);
    }
    active.swap(still);
  }
  rep.iterations = it;
  // The true residual, one more product (the recurrence drifts in floating point).
  const MatrixXd trueR = B - multiply(rep.X);
  for (Index j = 0; j < k; ++j) {
    const double rel = bnorm[j] > 0 ? trueR.col(j).norm() / bnorm[j] : 0.0;
    rep.max_relative_residual = std::max(rep.max_relative_residual, rel);
    // 10x slack on the recursive criterion for the drift of the true residual.
    if (!(rel <= 10 * options_.tolerance)) ++rep.unconverged;
  }
  if (!rep.X.allFinite()) throw numerical_error("cg back end: the iteration produced non-finite values");
  return rep;
}

void ConjugateGradient::record(const SolveReport& rep, const char* what) const {
  // The summary reports the latest solve; NO_CONVERGENCE stays until the next compute().
  // (Solver::summary() is the base class's member; a solve is logically const.)
  const std::lock_guard<std::mutex> lock(record_mutex_);
  Summary& s = summary_;
  s.iterations = rep.iterations;
  s.residual = rep.max_relative_residual;
  if (rep.unconverged > 0) {
    s.termination = TerminationType::NO_CONVERGENCE;
    std::ostringstream msg;
    msg << "cg did not converge (" << what << "): " << rep.unconverged << " of " << rep.X.cols()
        << " right-hand sides above tolerance " << options_.tolerance << " after " << rep.iterations
        << " iterations (max_iterations " << options_.max_iterations << "), relative residual "
        << rep.max_relative_residual;
    s.message = msg.str();
  }
  s.peak_memory_bytes = peak_memory_bytes();
}

MatrixXd ConjugateGradient::solve(const MatrixXd& B) const {
  const SolveReport rep = batched_cg(B, false);
  record(rep, "solve");
  return rep.X;
}

VectorXd ConjugateGradient::predictive_weights(const VectorXd& r) const {
  const auto t0 = std::chrono::steady_clock::now();
  const SolveReport rep = batched_cg(r, false);
  record(rep, "training solve");
  const std::lock_guard<std::mutex> lock(record_mutex_);
  summary_.seconds += seconds_since(t0);
  return rep.X.col(0);
}

MatrixXd ConjugateGradient::inverse_quadratic(const MatrixXd& B) const {
  const MatrixXd Q = B.transpose() * solve(B);
  return 0.5 * (Q + Q.transpose());
}

MatrixXd ConjugateGradient::draw_probes() const {
  const Index n = size_, t = options_.probe_vectors;
  std::mt19937_64 rng(options_.seed);
  MatrixXd Bp(n, t);
  if (options_.preconditioner == "pivchol") {  // b = L g1 + D^{1/2} g2 ~ N(0, P)
    std::normal_distribution<double> z;
    MatrixXd G1(L_.cols(), t), G2(n, t);
    for (Index i = 0; i < G1.size(); ++i) G1.data()[i] = z(rng);
    for (Index i = 0; i < G2.size(); ++i) G2.data()[i] = z(rng);
    Bp = L_ * G1 + D_.cwiseSqrt().asDiagonal() * G2;
  } else {  // Rademacher z; b = P^{1/2} z (P = I or diag A)
    for (Index i = 0; i < Bp.size(); ++i) Bp.data()[i] = (rng() & 1u) ? 1.0 : -1.0;
    if (options_.preconditioner == "jacobi") Bp = jacobi_inv_.cwiseInverse().cwiseSqrt().asDiagonal() * Bp;
  }
  return Bp;
}

ConjugateGradient::Stochastic ConjugateGradient::estimate_log_det(const MatrixXd& extra_rhs,
                                                                  MatrixXd* extra_solutions) const {
  Stochastic st;
  st.probes = draw_probes();
  const Index t = st.probes.cols(), e = extra_rhs.cols();
  MatrixXd rhs(size_, e + t);
  rhs << extra_rhs, st.probes;
  const SolveReport rep = batched_cg(rhs, true);
  record(rep, "log-determinant probes");
  VectorXd samples(t);
  for (Index i = 0; i < t; ++i) {
    const size_t j = static_cast<size_t>(e + i);
    samples[i] = rep.rz0[j] * lanczos_log_quadrature(rep.alphas[j], rep.betas[j], options_.lanczos_steps);
  }
  const auto [mean, se] = mean_and_se(samples);
  st.log_det = log_det_P_ + mean;
  st.log_det_se = se;
  st.solutions = rep.X.rightCols(t);
  st.precond_probes = precondition(st.probes);
  if (extra_solutions) *extra_solutions = rep.X.leftCols(e);
  return st;
}

double ConjugateGradient::log_determinant() const {
  require_ready("log_determinant");
  return estimate_log_det(MatrixXd(size_, 0), nullptr).log_det;
}

namespace {
// tau_i = (P^{-1} b_i)^T dA (A^{-1} b_i) for every probe, through the symmetric part.
MatrixXd hutchinson_samples(const CovarianceSource& A, const MatrixXd& Pb, const MatrixXd& X) {
  MatrixXd samples(A.num_params(), Pb.cols());
  for (Index i = 0; i < Pb.cols(); ++i) {
    const MatrixXd W = 0.5 * (Pb.col(i) * X.col(i).transpose() + X.col(i) * Pb.col(i).transpose());
    samples.col(i) = A.contract_param_gradient(W);
  }
  return samples;
}
}  // namespace

VectorXd ConjugateGradient::lml_gradient(const CovarianceSource& A, const VectorXd& alpha) const {
  require_ready("lml_gradient");
  const Stochastic st = estimate_log_det(MatrixXd(size_, 0), nullptr);
  const MatrixXd samples = hutchinson_samples(A, st.precond_probes, st.solutions);
  const MatrixXd aa = alpha * alpha.transpose();
  return 0.5 * (A.contract_param_gradient(aa) - samples.rowwise().mean());
}

Solver::LmlEstimate ConjugateGradient::log_marginal_likelihood(const CovarianceSource& A, const VectorXd& r,
                                                               bool with_gradient) const {
  require_ready("log_marginal_likelihood");
  if (r.size() != size_) throw usage_error("cg back end: residual has the wrong length");
  MatrixXd alpha_m;
  const Stochastic st = estimate_log_det(r, &alpha_m);
  const VectorXd alpha = alpha_m.col(0);
  LmlEstimate e;
  e.value = detail::gaussian_log_likelihood(r.dot(alpha), st.log_det, size_);
  e.standard_error = 0.5 * st.log_det_se;
  if (with_gradient) {
    const MatrixXd samples = hutchinson_samples(A, st.precond_probes, st.solutions);
    const MatrixXd aa = alpha * alpha.transpose();
    const VectorXd data_term = A.contract_param_gradient(aa);
    e.gradient.resize(samples.rows());
    e.gradient_standard_error.resize(samples.rows());
    for (Index p = 0; p < samples.rows(); ++p) {
      const auto [mean, se] = mean_and_se(samples.row(p).transpose());
      e.gradient[p] = 0.5 * (data_term[p] - mean);
      e.gradient_standard_error[p] = 0.5 * se;
    }
  }
  return e;
}

}  // namespace gpis::solvers
