#include "gpis/solvers/subset_of_regressors.h"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <numeric>
#include <sstream>

#include "gpis/error.h"
#include "gpis/solvers/inducing_selection.h"
#include "lapack.h"
#include "solver_common.h"

namespace gpis::solvers {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
// Lower Cholesky factor of the symmetric M (lower triangle read), with the dense
// back end's jitter escalation. Returns false when M stays indefinite.
bool cholesky_with_jitter(const MatrixXd& M, const SolverOptions& o, MatrixXd& L, Summary& s) {
  const double scale = M.diagonal().mean();
  double eps = o.jitter_initial, jitter = 0;
  for (int attempt = 0;; ++attempt) {
    MatrixXd J = M;
    if (attempt > 0) {
      jitter = eps * scale;
      J.diagonal().array() += jitter;
      eps *= 10;
    }
    Eigen::LLT<MatrixXd, Eigen::Lower> llt(J);
    if (llt.info() == Eigen::Success) {
      L = llt.matrixL();
      s.jitter = std::max(s.jitter, jitter);
      s.jitter_attempts += attempt;
      return true;
    }
    if (eps > o.jitter_max * (1 + 1e-12)) return false;
  }
}

// Checks m against n; FATAL_ERROR summary when out of range.
bool check_size(const char* who, int m, Index n, Summary& s) {
  if (n == 0) {
    s.termination = TerminationType::FATAL_ERROR;
    s.message = std::string(who) + ": no observations";
    return false;
  }
  if (m <= 0 || m > n) {
    s.termination = TerminationType::FATAL_ERROR;
    s.message = std::string(who) + ": --inducing m = " + std::to_string(m) + " must lie in [1, n = " +
                std::to_string(n) + "]";
    return false;
  }
  return true;
}

MatrixXd gather(const MatrixXd& X, const std::vector<Index>& rows) {
  MatrixXd out(static_cast<Index>(rows.size()), X.cols());
  for (size_t a = 0; a < rows.size(); ++a) out.row(static_cast<Index>(a)) = X.row(rows[a]);
  return out;
}

// A successful fit: SUCCESS, the message "<description>[; jitter J added]", the wall time
// since start and the peak memory.
void finish(Summary& s, const std::ostringstream& description, std::chrono::steady_clock::time_point start) {
  s.termination = TerminationType::SUCCESS;
  std::ostringstream msg;
  msg << description.str();
  if (s.jitter > 0) msg << "; jitter " << s.jitter << " added";
  s.message = msg.str();
  s.seconds = detail::seconds_since(start);
  s.peak_memory_bytes = peak_memory_bytes();
  s.iterations = 1;
}
}  // namespace

// ------------------------------------------------------------------ sor
Summary SubsetOfRegressors::compute(const CovarianceSource& A) {
  const auto start = std::chrono::steady_clock::now();
  fitted_ = false;
  summary_ = Summary{};
  size_ = A.size();
  const Index n = size_;
  if (!check_size("sor", options_.inducing, n, summary_)) return summary_;
  if (options_.variance != "sor" && options_.variance != "dtc" && options_.variance != "fitc") {
    summary_.termination = TerminationType::FATAL_ERROR;
    summary_.message = "sor: --variance must be sor, dtc or fitc (got '" + options_.variance + "')";
    return summary_;
  }
  fitc_ = options_.variance == "fitc";
  sor_variance_ = options_.variance == "sor";
  // K_fu, its scaled copy for the rank-n update, and (FITC) L_uu^{-1} K_uf: n x m each.
  const double nm = 8.0 * static_cast<double>(n) * options_.inducing;
  if (refuse_memory((fitc_ ? 3 : 2) * nm, "sor: the n x m cross covariance (n = " + std::to_string(n) +
                                              ", m = " + std::to_string(options_.inducing) + ")", summary_))
    return summary_;
  InducingSet set;
  try {
    set = select_inducing(A, options_.inducing, options_.selection, options_.seed);
  } catch (const Error& e) {
    summary_.termination = TerminationType::FATAL_ERROR;
    summary_.message = std::string("sor: ") + e.what();
    return summary_;
  }
  u_ = set.indices;
  const Index m = static_cast<Index>(u_.size());
  poll_cancelled("sor back end");
  if (set.columns.size() == 0) {
    std::vector<Index> all(static_cast<size_t>(n));
    std::iota(all.begin(), all.end(), Index{0});
    Kfu_ = A.block(all, u_);
    poll_cancelled("sor back end");
  } else {
    Kfu_ = std::move(set.columns);
  }
  MatrixXd Kuu = gather(Kfu_, u_);
  Kuu = 0.5 * (Kuu + Kuu.transpose());
  if (!cholesky_with_jitter(Kuu, options_, Luu_, summary_)) {
    summary_.termination = TerminationType::FAILURE;
    summary_.message = "sor: K_uu of the " + std::to_string(m) + " inducing points is not positive definite "
                       "even with the maximum jitter";
    return summary_;
  }
  lambda_ = A.noise_diagonal();
  if (fitc_) {  // Lambda_ii += K_ii - Q_ii, Q_ii = |L_uu^{-1} K_u,i|^2
    const MatrixXd V = Luu_.triangularView<Eigen::Lower>().solve(Kfu_.transpose());
    lambda_ += (kernel_diagonal(A) - V.colwise().squaredNorm().transpose()).cwiseMax(0.0);
  }
  if (!lambda_.allFinite() || (lambda_.array() <= 0).any()) {
    summary_.termination = TerminationType::FAILURE;
    summary_.message = "sor: the noise variances must be positive and finite (SoR needs Lambda > 0)";
    return summary_;
  }
  // S = K_uu + K_uf Lambda^{-1} K_fu by BLAS rank-k updates (dsyrk) over blocks of
  // rows of Lambda^{-1/2} K_fu (one block-sized buffer, not a second n x m matrix).
  MatrixXd S = Luu_ * Luu_.transpose();  // K_uu with the jitter actually used
  {
    constexpr Index kRows = 8192;
    const VectorXd scale = lambda_.cwiseInverse().cwiseSqrt();
    MatrixXd Phi(std::min(kRows, n), m);
    const int mi = static_cast<int>(m);
    const double one = 1.0;
    for (Index r0 = 0; r0 < n; r0 += kRows) {
      poll_cancelled("sor back end");
      const Index len = std::min(kRows, n - r0);
      Phi.topRows(len) = scale.segment(r0, len).asDiagonal() * Kfu_.middleRows(r0, len);
      const int li = static_cast<int>(len), ld = static_cast<int>(Phi.rows());
      dsyrk_("L", "T", &mi, &li, &one, Phi.data(), &ld, &one, S.data(), &mi);
    }
  }
  S.triangularView<Eigen::StrictlyUpper>() = S.transpose();
  if (!cholesky_with_jitter(S, options_, LS_, summary_)) {
    summary_.termination = TerminationType::FAILURE;
    summary_.message = "sor: S = K_uu + K_uf Lambda^{-1} K_fu is not positive definite";
    return summary_;
  }
  log_det_ = 2 * LS_.diagonal().array().log().sum() - 2 * Luu_.diagonal().array().log().sum() +
             lambda_.array().log().sum();
  fitted_ = true;
  std::ostringstream msg;
  msg << "subset of regressors: m = " << m << " of n = " << n << " (" << options_.selection << " selection, "
      << options_.variance << " variance)";
  finish(summary_, msg, start);
  return summary_;
}

void SubsetOfRegressors::require_fit(const char* what) const {
  detail::require_computed(fitted_, "sor", what);
}

MatrixXd SubsetOfRegressors::gather_rows(const MatrixXd& C) const {
  if (C.rows() != size_) throw usage_error("sor back end: cross covariance has the wrong number of rows");
  return gather(C, u_);
}

MatrixXd SubsetOfRegressors::solve(const MatrixXd& B) const {
  require_fit("solve");
  if (B.rows() != size_) throw usage_error("sor back end: right-hand side has the wrong number of rows");
  // Woodbury: A^{-1} B = Lambda^{-1} B - Lambda^{-1} K_fu S^{-1} K_uf Lambda^{-1} B.
  const MatrixXd LB = lambda_.cwiseInverse().asDiagonal() * B;
  MatrixXd T = Kfu_.transpose() * LB;
  LS_.triangularView<Eigen::Lower>().solveInPlace(T);
  LS_.transpose().triangularView<Eigen::Upper>().solveInPlace(T);
  return LB - lambda_.cwiseInverse().asDiagonal() * (Kfu_ * T);
}

MatrixXd SubsetOfRegressors::inverse_quadratic(const MatrixXd& B) const {
  MatrixXd Q = B.transpose() * solve(B);
  return 0.5 * (Q + Q.transpose());
}

double SubsetOfRegressors::log_determinant() const {
  require_fit("log_determinant");
  return log_det_;
}

VectorXd SubsetOfRegressors::predictive_weights(const VectorXd& r) const {
  require_fit("predictive_weights");
  if (r.size() != size_) throw usage_error("sor back end: residual has the wrong length");
  // w_u = S^{-1} K_uf Lambda^{-1} r, scattered onto u: then C^T w = K_qu w_u, the SoR mean.
  VectorXd wu = Kfu_.transpose() * r.cwiseQuotient(lambda_);
  LS_.triangularView<Eigen::Lower>().solveInPlace(wu);
  LS_.transpose().triangularView<Eigen::Upper>().solveInPlace(wu);
  VectorXd w = VectorXd::Zero(size_);
  for (size_t a = 0; a < u_.size(); ++a) w[u_[a]] = wu[static_cast<Index>(a)];
  return w;
}

MatrixXd SubsetOfRegressors::predictive_covariance_blocks(const MatrixXd& C, const MatrixXd& P, int block) const {
  require_fit("predictive_covariance_blocks");
  const MatrixXd Cu = gather_rows(C);
  const MatrixXd W = LS_.triangularView<Eigen::Lower>().solve(Cu);  // K_qu S^{-1} K_uq = W^T W
  MatrixXd V;
  if (!sor_variance_) V = Luu_.triangularView<Eigen::Lower>().solve(Cu);  // Q_qq = V^T V
  MatrixXd out(block, C.cols());
  for (Index c = 0; c + block <= C.cols(); c += block) {
    out.middleCols(c, block).noalias() = W.middleCols(c, block).transpose() * W.middleCols(c, block);
    if (!sor_variance_)
      out.middleCols(c, block) += P.middleCols(c, block) - V.middleCols(c, block).transpose() * V.middleCols(c, block);
  }
  return out;
}

MatrixXd SubsetOfRegressors::predictive_covariance(const MatrixXd& C, const MatrixXd& P) const {
  require_fit("predictive_covariance");
  const MatrixXd Cu = gather_rows(C);
  const MatrixXd W = LS_.triangularView<Eigen::Lower>().solve(Cu);
  MatrixXd out = W.transpose() * W;
  if (!sor_variance_) {
    const MatrixXd V = Luu_.triangularView<Eigen::Lower>().solve(Cu);
    out += P - V.transpose() * V;
  }
  return out;
}

Solver::LmlEstimate SubsetOfRegressors::log_marginal_likelihood(const CovarianceSource& A, const VectorXd& r,
                                                                bool with_gradient) const {
  require_fit("log_marginal_likelihood");
  const VectorXd alpha = solve(r);
  LmlEstimate e;
  e.value = detail::gaussian_log_likelihood(r.dot(alpha), log_det_, size_);
  if (with_gradient) {
    e.gradient = lml_gradient(A, alpha);
    e.gradient_standard_error = VectorXd::Zero(e.gradient.size());
  }
  return e;
}

// d/dtheta [-1/2 r^T A^{-1} r - 1/2 log det A] = 1/2 tr(W dA), W = alpha alpha^T - A^{-1},
// never formed. With H = K_fu K_uu^{-1} (n x m),
//   dQ = dK_fu H^T + H dK_uf - H dK_uu H^T, so
//   tr(W dQ) = 2 sum_{i,a} (W H)_{ia} dK(i,u_a) - sum_{ab} (H^T W H)_{ab} dK(u_a,u_b),
//   W H = alpha (H^T alpha)^T - A^{-1} H,  H^T W H = (H^T alpha)(H^T alpha)^T - H^T A^{-1} H,
//   diag W = alpha^2 - diag A^{-1},  diag A^{-1} = 1/Lambda - |L_S^{-1} K_uf Lambda^{-1}|^2 (columnwise).
// SoR/DTC: dA = dQ + dSigma. FITC: dA = dQ + diag(dK + dSigma - dQ), i.e. W -> W - diag W in
// the dQ terms plus the diagonal contraction of dK + dSigma.
VectorXd SubsetOfRegressors::lml_gradient(const CovarianceSource& A, const VectorXd& alpha) const {
  require_fit("lml_gradient");
  const Index m = static_cast<Index>(u_.size());
  // H = K_fu K_uu^{-1} = (K_uu^{-1} K_uf)^T.
  MatrixXd Ht = Kfu_.transpose();
  Luu_.triangularView<Eigen::Lower>().solveInPlace(Ht);
  Luu_.transpose().triangularView<Eigen::Upper>().solveInPlace(Ht);
  const MatrixXd H = Ht.transpose();
  const MatrixXd AiH = solve(H);
  const VectorXd Ha = Ht * alpha;
  MatrixXd WH = alpha * Ha.transpose() - AiH;          // n x m
  MatrixXd HWH = Ha * Ha.transpose() - H.transpose() * AiH;  // m x m
  const MatrixXd G = LS_.triangularView<Eigen::Lower>().solve(Kfu_.transpose() * lambda_.cwiseInverse().asDiagonal());
  const VectorXd diagW = alpha.cwiseAbs2() - (lambda_.cwiseInverse() - G.colwise().squaredNorm().transpose());
  if (fitc_) {  // W' = W - diag W
    WH -= diagW.asDiagonal() * H;
    HWH -= H.transpose() * diagW.asDiagonal() * H;
  }
  MatrixXd M = 2 * WH;
  for (Index a = 0; a < m; ++a) M.row(u_[static_cast<size_t>(a)]) -= HWH.row(a);
  VectorXd g = A.contract_kernel_gradient_cross(u_, M) + A.contract_noise_gradient(diagW);
  if (fitc_) g += A.contract_kernel_gradient_diagonal(diagW);
  return 0.5 * g;
}

// ------------------------------------------------------------------ sod
Summary SubsetOfData::compute(const CovarianceSource& A) {
  const auto start = std::chrono::steady_clock::now();
  fitted_ = false;
  summary_ = Summary{};
  size_ = A.size();
  if (!check_size("sod", options_.inducing, size_, summary_)) return summary_;
  // The farthest and greedy rules keep the n x m columns they compute.
  if (options_.selection != "random" &&
      refuse_memory(8.0 * static_cast<double>(size_) * options_.inducing,
                    "sod: " + options_.selection + " selection's n x m columns (n = " + std::to_string(size_) +
                        ", m = " + std::to_string(options_.inducing) + ")",
                    summary_))
    return summary_;
  try {
    u_ = select_inducing(A, options_.inducing, options_.selection, options_.seed).indices;
  } catch (const Error& e) {
    summary_.termination = TerminationType::FATAL_ERROR;
    summary_.message = std::string("sod: ") + e.what();
    return summary_;
  }
  poll_cancelled("sod back end");
  MatrixXd Auu = A.block(u_, u_);
  const VectorXd noise = A.noise_diagonal();
  for (size_t a = 0; a < u_.size(); ++a) Auu(static_cast<Index>(a), static_cast<Index>(a)) += noise[u_[a]];
  if (!cholesky_with_jitter(Auu, options_, L_, summary_)) {
    summary_.termination = TerminationType::FAILURE;
    summary_.message = "sod: the covariance of the active set is not positive definite even with the maximum jitter";
    return summary_;
  }
  fitted_ = true;
  std::ostringstream msg;
  msg << "subset of data: exact GP on m = " << u_.size() << " of n = " << size_ << " observations ("
      << options_.selection << " selection)";
  finish(summary_, msg, start);
  return summary_;
}

void SubsetOfData::require_fit(const char* what) const {
  detail::require_computed(fitted_, "sod", what);
}

MatrixXd SubsetOfData::solve(const MatrixXd& B) const {
  require_fit("solve");
  if (B.rows() != size_) throw usage_error("sod back end: right-hand side has the wrong number of rows");
  MatrixXd Xu = gather(B, u_);
  L_.triangularView<Eigen::Lower>().solveInPlace(Xu);
  L_.transpose().triangularView<Eigen::Upper>().solveInPlace(Xu);
  MatrixXd X = MatrixXd::Zero(B.rows(), B.cols());
  for (size_t a = 0; a < u_.size(); ++a) X.row(u_[a]) = Xu.row(static_cast<Index>(a));
  return X;
}

MatrixXd SubsetOfData::inverse_quadratic(const MatrixXd& B) const {
  require_fit("inverse_quadratic");
  if (B.rows() != size_) throw usage_error("sod back end: right-hand side has the wrong number of rows");
  const MatrixXd V = L_.triangularView<Eigen::Lower>().solve(gather(B, u_));
  return V.transpose() * V;
}

double SubsetOfData::log_determinant() const {
  require_fit("log_determinant");
  return 2 * L_.diagonal().array().log().sum();
}

VectorXd SubsetOfData::lml_gradient(const CovarianceSource& A, const VectorXd& alpha) const {
  require_fit("lml_gradient");
  // 1/2 tr((a_u a_u^T - A_uu^{-1}) dA_uu) on the active set.
  const Index m = static_cast<Index>(u_.size());
  const VectorXd au = gather(alpha, u_);
  MatrixXd Ainv = MatrixXd::Identity(m, m);
  L_.triangularView<Eigen::Lower>().solveInPlace(Ainv);
  L_.transpose().triangularView<Eigen::Upper>().solveInPlace(Ainv);
  const MatrixXd Wuu = au * au.transpose() - Ainv;
  MatrixXd M = MatrixXd::Zero(size_, m);
  VectorXd diag = VectorXd::Zero(size_);
  for (Index a = 0; a < m; ++a) {
    M.row(u_[static_cast<size_t>(a)]) = Wuu.row(a);
    diag[u_[static_cast<size_t>(a)]] = Wuu(a, a);
  }
  return 0.5 * (A.contract_kernel_gradient_cross(u_, M) + A.contract_noise_gradient(diag));
}

Solver::LmlEstimate SubsetOfData::log_marginal_likelihood(const CovarianceSource& A, const VectorXd& r,
                                                          bool with_gradient) const {
  require_fit("log_marginal_likelihood");
  if (r.size() != size_) throw usage_error("sod back end: residual has the wrong length");
  const VectorXd alpha = solve(r);
  LmlEstimate e;
  e.value = detail::gaussian_log_likelihood(r.dot(alpha), log_determinant(), static_cast<Index>(u_.size()));
  if (with_gradient) {
    e.gradient = lml_gradient(A, alpha);
    e.gradient_standard_error = VectorXd::Zero(e.gradient.size());
  }
  return e;
}

}  // namespace gpis::solvers
