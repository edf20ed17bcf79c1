#include "gpis/solvers/dense_cholesky.h"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "gpis/error.h"
#include "gpis/solvers/gram.h"
#include "lapack.h"
#include "solver_common.h"

namespace gpis::solvers {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
int as_int(Index n) {
  if (n > std::numeric_limits<int>::max()) throw usage_error("dense back end: matrix too large for LAPACK");
  return static_cast<int>(n);
}

// dpotrf of the lower triangle of the n x n column-major matrix a, in tiles of `tile` columns with
// `poll()` between the BLAS calls, so that a stop request is seen within one tile's work: for each
// tile column, factor its diagonal block, solve the panel below it, then update the trailing
// matrix a block column at a time (right-looking blocked Cholesky). Returns dpotrf's info: the
// order of the first leading minor that is not positive, 0 on success.
template <class Poll>
int tiled_potrf(double* a, int n, int tile, const Poll& poll) {
  const double one = 1.0, minus_one = -1.0;
  const auto at = [&](int row, int col) { return a + row + static_cast<Index>(col) * n; };
  for (int k = 0; k < n; k += tile) {
    const int w = std::min(tile, n - k);
    int info = 0;
    dpotrf_("L", &w, at(k, k), &n, &info);
    if (info != 0) return info < 0 ? info : k + info;
    const int rest = n - k - w;
    if (rest == 0) break;
    poll();
    dtrsm_("R", "L", "T", "N", &rest, &w, &one, at(k, k), &n, at(k + w, k), &n);
    for (int j = k + w; j < n; j += tile) {
      poll();
      const int wj = std::min(tile, n - j), below = n - j - wj;
      dsyrk_("L", "N", &wj, &w, &minus_one, at(j, k), &n, &one, at(j, j), &n);
      if (below > 0) dgemm_("N", "T", &below, &wj, &w, &minus_one, at(j + wj, k), &n, at(j, k), &n, &one, at(j + wj, j), &n);
    }
  }
  return 0;
}

}  // namespace

Summary DenseCholesky::compute(const CovarianceSource& A) {
  const auto start = std::chrono::steady_clock::now();
  BlasThreads threads(options_.threads);
  factorised_ = false;
  summary_ = Summary{};
  size_ = A.size();
  const int n = as_int(size_);
  if (n == 0) {
    summary_.termination = TerminationType::FATAL_ERROR;
    summary_.message = "dense back end: no observations";
    return summary_;
  }
  if (refuse_memory(8.0 * n * static_cast<double>(n),
                    "dense back end: the " + std::to_string(n) + " x " + std::to_string(n) + " covariance", summary_))
    return summary_;
  L_.resize(n, n);
  advise_huge_pages(L_.data(), sizeof(double) * static_cast<std::size_t>(L_.size()));
  A.assemble_lower(L_);
  poll_cancelled("dense back end");
  const VectorXd diagonal = L_.diagonal();
  if (!diagonal.allFinite() || (diagonal.array() <= 0).any()) {
    summary_.termination = TerminationType::FAILURE;
    summary_.message = "covariance diagonal is not positive and finite (check noise and hyperparameters)";
    return summary_;
  }
  const double scale = diagonal.mean();
  double jitter = 0;
  double eps = options_.jitter_initial;
  int info = 0;
  for (int attempt = 0;; ++attempt) {
    if (attempt > 0) {  // re-assemble: dpotrf overwrote the matrix
      A.assemble_lower(L_);
      poll_cancelled("dense back end");
      jitter = eps * scale;
      L_.diagonal().array() += jitter;
      eps *= 10;
    }
    // One dpotrf (~0.4 s at n = 4096 on two cores) unless a stop hook is set and the
    // matrix is larger: then in tiles, polled between them.
    if (has_cancel_hook() && n > kUntiledCholeskyMax)
      info = tiled_potrf(L_.data(), n, kCholeskyTile, [this] { poll_cancelled("dense back end"); });
    else
      dpotrf_("L", &n, L_.data(), &n, &info);
    summary_.jitter_attempts = attempt;
    if (info == 0) break;
    if (info < 0 || eps > options_.jitter_max * (1 + 1e-12)) break;
  }
  summary_.jitter = jitter;
  summary_.seconds = detail::seconds_since(start);
  summary_.peak_memory_bytes = peak_memory_bytes();
  summary_.iterations = 1;
  std::ostringstream msg;
  if (info != 0) {
    summary_.termination = TerminationType::FAILURE;
    msg << "covariance is not positive definite (leading minor " << info << " of " << n
        << ") even after jitter " << jitter << " = " << (jitter / scale)
        << " x mean diagonal (the allowed maximum is " << options_.jitter_max << ")";
  } else {
    summary_.termination = TerminationType::SUCCESS;
    factorised_ = true;
    msg << "dense Cholesky of " << n << " x " << n;
    if (summary_.jitter_attempts > 0)
      msg << "; jitter " << jitter << " (" << (jitter / scale) << " x mean diagonal) added after "
          << summary_.jitter_attempts << " escalation step(s)";
  }
  summary_.message = msg.str();
  return summary_;
}

void DenseCholesky::require_factor(const char* what) const {
  detail::require_computed(factorised_, "dense", what);
}

MatrixXd DenseCholesky::solve(const MatrixXd& B) const {
  require_factor("solve");
  if (B.rows() != size_) throw usage_error("dense back end: right-hand side has the wrong number of rows");
  MatrixXd X = B;
  const int n = as_int(size_), nrhs = as_int(B.cols());
  int info = 0;
  if (nrhs > 0) dpotrs_("L", &n, &nrhs, L_.data(), &n, X.data(), &n, &info);
  return X;
}

MatrixXd DenseCholesky::whiten(const MatrixXd& B) const {
  require_factor("whiten");
  if (B.rows() != size_) throw usage_error("dense back end: right-hand side has the wrong number of rows");
  MatrixXd V = B;
  const int n = as_int(size_), m = as_int(B.cols());
  const double one = 1.0;
  if (m == 0) return V;
  // Many right-hand sides: the columns are split over OpenMP threads, each calling a
  // single-threaded dtrsm, so the thread pool that built the cross covariance (the
  // kernels' OpenMP Gram) also solves, instead of OpenBLAS's own threads competing with
  // its spinning workers for the same cores. Only where BLAS would have used threads.
  const int threads = omp_in_parallel() ? 1 : std::min(omp_get_max_threads(), blas_threads());
  if (threads > 1 && m >= 256 * threads) {
    const BlasThreads single(1);
    const int per = (m + threads - 1) / threads;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < threads; ++t) {
      const int c0 = t * per, len = std::min(per, m - c0);
      if (len > 0)
        dtrsm_("L", "L", "N", "N", &n, &len, &one, L_.data(), &n, V.data() + static_cast<Index>(c0) * n, &n);
    }
    return V;
  }
  dtrsm_("L", "L", "N", "N", &n, &m, &one, L_.data(), &n, V.data(), &n);
  return V;
}

MatrixXd DenseCholesky::inverse_quadratic(const MatrixXd& B) const {
  return gram_of_columns(whiten(B));
}

MatrixXd DenseCholesky::inverse_quadratic_blocks(const MatrixXd& B, int block) const {
  const MatrixXd V = whiten(B);
  MatrixXd out(block, B.cols());
  for (Index c = 0; c + block <= B.cols(); c += block)
    out.middleCols(c, block).noalias() = V.middleCols(c, block).transpose() * V.middleCols(c, block);
  return out;
}

double DenseCholesky::log_determinant() const {
  require_factor("log_determinant");
  return 2.0 * L_.diagonal().array().log().sum();
}

VectorXd DenseCholesky::lml_gradient(const CovarianceSource& A, const VectorXd& alpha) const {
  require_factor("lml_gradient");
  BlasThreads threads(options_.threads);
  // W = alpha alpha^T - A^{-1} (lower triangle); A^{-1} from the factor by dpotri.
  MatrixXd W = L_;
  const int n = as_int(size_);
  int info = 0;
  dpotri_("L", &n, W.data(), &n, &info);
  if (info != 0) throw numerical_error("dense back end: dpotri failed (info " + std::to_string(info) + ")");
  for (Index j = 0; j < size_; ++j)
    W.col(j).tail(size_ - j) = alpha.tail(size_ - j) * alpha[j] - W.col(j).tail(size_ - j);
  return 0.5 * A.contract_param_gradient(W);
}

}  // namespace gpis::solvers
