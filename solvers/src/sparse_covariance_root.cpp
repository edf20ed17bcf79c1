// A root of a sparse covariance by CHOLMOD's supernodal factor (see sparse_covariance_root.h).
#include "gpis/solvers/sparse_covariance_root.h"

#include <cholmod.h>

#include <algorithm>
#include <climits>
#include <string>
#include <vector>

#include "cholmod_common.h"
#include "gpis/error.h"
#include "lapack.h"

namespace gpis::solvers {

using Eigen::Index;
using Eigen::MatrixXd;
using Long = SuiteSparse_long;

struct SparseCovarianceRoot::Impl {
  detail::OwnCholmodCommon common;
  cholmod_factor* L = nullptr;
  Impl() { common.c.supernodal = CHOLMOD_SUPERNODAL; }
  ~Impl() { free(); }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  void free() {
    if (L) cholmod_l_free_factor(&L, &common.c);
    L = nullptr;
  }
};

SparseCovarianceRoot::SparseCovarianceRoot() : impl_(std::make_unique<Impl>()) {}
SparseCovarianceRoot::~SparseCovarianceRoot() = default;

namespace {
// CHOLMOD's copy of the lower triangle (stype -1); nullptr when it cannot be allocated.
cholmod_sparse* cholmod_lower(const Eigen::SparseMatrix<double>& lower, cholmod_common& c) {
  Eigen::SparseMatrix<double> A = lower;
  A.makeCompressed();
  const Index n = A.rows(), nnz = A.nonZeros();
  cholmod_sparse* S = cholmod_l_allocate_sparse(static_cast<size_t>(n), static_cast<size_t>(n), static_cast<size_t>(nnz),
                                                true, true, -1, CHOLMOD_REAL, &c);
  if (!S) return nullptr;
  Long* sp = static_cast<Long*>(S->p);
  Long* si = static_cast<Long*>(S->i);
  double* sx = static_cast<double*>(S->x);
  for (Index j = 0; j <= n; ++j) sp[j] = A.outerIndexPtr()[j];
  for (Index e = 0; e < nnz; ++e) {
    si[e] = A.innerIndexPtr()[e];
    sx[e] = A.valuePtr()[e];
  }
  return S;
}
}  // namespace

Eigen::ComputationInfo SparseCovarianceRoot::analyzePattern(const Eigen::SparseMatrix<double>& lower) {
  Impl& m = *impl_;
  m.free();
  size_ = 0;
  info_ = Eigen::InvalidInput;
  if (lower.rows() != lower.cols() || lower.rows() == 0) {
    message_ = "the covariance is not square or is empty";
    return info_;
  }
  cholmod_common& c = m.common.c;
  cholmod_sparse* S = cholmod_lower(lower, c);
  if (!S) {
    info_ = Eigen::NumericalIssue;
    message_ = std::string("cannot allocate the matrix (") + detail::cholmod_status_name(c.status) + ")";
    return info_;
  }
  c.nmethods = 1;
  c.method[0].ordering = CHOLMOD_AMD;
  c.postorder = true;
  m.L = cholmod_l_analyze(S, &c);
  const int status = c.status;
  cholmod_l_free_sparse(&S, &c);
  if (!m.L || status < CHOLMOD_OK) {
    m.free();
    info_ = Eigen::NumericalIssue;
    message_ = std::string("cholmod_analyze failed (") + detail::cholmod_status_name(status) + ")";
    return info_;
  }
  pattern_size_ = lower.rows();
  info_ = Eigen::Success;
  message_ = "analysed";
  return info_;
}

Eigen::ComputationInfo SparseCovarianceRoot::factorize(const Eigen::SparseMatrix<double>& lower) {
  Impl& m = *impl_;
  size_ = 0;
  if (!m.L || lower.rows() != pattern_size_ || lower.cols() != pattern_size_) {
    info_ = Eigen::InvalidInput;
    message_ = "factorize before analyzePattern of a matrix this size";
    return info_;
  }
  cholmod_common& c = m.common.c;
  cholmod_sparse* S = cholmod_lower(lower, c);
  if (!S) {
    info_ = Eigen::NumericalIssue;
    message_ = std::string("cannot allocate the matrix (") + detail::cholmod_status_name(c.status) + ")";
    return info_;
  }
  cholmod_l_factorize(S, m.L, &c);
  const int status = c.status;
  cholmod_l_free_sparse(&S, &c);
  const Index n = lower.rows();
  info_ = Eigen::NumericalIssue;
  if (status == CHOLMOD_NOT_POSDEF || m.L->minor < m.L->n)
    message_ = "not positive definite (the factor stopped at column " + std::to_string(m.L->minor) + " of " + std::to_string(n) + ")";
  else if (status < CHOLMOD_OK)
    message_ = std::string("cholmod_factorize failed (") + detail::cholmod_status_name(status) + ")";
  else if (!m.L->is_super || !m.L->is_ll)
    message_ = "CHOLMOD returned a factor that is not supernodal LL'";
  else {
    size_ = n;
    info_ = Eigen::Success;
    message_ = "ok";
  }
  return info_;
}

Eigen::ComputationInfo SparseCovarianceRoot::compute(const Eigen::SparseMatrix<double>& lower) {
  if (analyzePattern(lower) != Eigen::Success) return info_;
  return factorize(lower);
}

double SparseCovarianceRoot::factor_entries() const {
  return impl_->L ? static_cast<double>(impl_->L->xsize) : 0.0;
}

MatrixXd SparseCovarianceRoot::multiply(const MatrixXd& Z) const {
  if (info_ != Eigen::Success || size_ == 0)
    throw numerical_error("sparse covariance root: multiply before a successful compute (" + message_ + ")");
  if (Z.rows() != size_) throw usage_error("sparse covariance root: Z has " + std::to_string(Z.rows()) + " rows, the covariance " +
                                           std::to_string(size_));
  if (Z.cols() > INT_MAX) throw usage_error("sparse covariance root: too many columns");
  const cholmod_factor* L = impl_->L;
  const Long* super = static_cast<const Long*>(L->super);
  const Long* pi = static_cast<const Long*>(L->pi);
  const Long* px = static_cast<const Long*>(L->px);
  const Long* rows = static_cast<const Long*>(L->s);
  const double* x = static_cast<const double*>(L->x);
  const Long* perm = static_cast<const Long*>(L->Perm);
  const int ncols = static_cast<int>(Z.cols());
  MatrixXd Y = MatrixXd::Zero(size_, Z.cols());  // L Z in the factor's order
  MatrixXd W;
  const double one = 1.0, zero = 0.0;
  for (Long s = 0; s < static_cast<Long>(L->nsuper); ++s) {
    const Long k1 = super[s], nscol = super[s + 1] - k1, nsrow = pi[s + 1] - pi[s];
    const double* block = x + px[s];  // nsrow x nscol, column-major; its top nscol rows lower triangular
    const int r = static_cast<int>(nsrow), k = static_cast<int>(nscol), below = r - k;
    W.resize(nsrow, Z.cols());
    W.topRows(nscol) = Z.middleRows(k1, nscol);
    const int ldw = static_cast<int>(W.rows());
    dtrmm_("L", "L", "N", "N", &k, &ncols, &one, block, &r, W.data(), &ldw);
    if (below > 0) {
      const int ldz = static_cast<int>(Z.rows());
      dgemm_("N", "N", &below, &ncols, &k, &one, block + nscol, &r, Z.data() + k1, &ldz, &zero, W.data() + nscol, &ldw);
    }
    const Long* srow = rows + pi[s];
    for (Index j = 0; j < Z.cols(); ++j)
      for (Long i = 0; i < nsrow; ++i) Y(srow[i], j) += W(i, j);
  }
  MatrixXd out(size_, Z.cols());
  for (Index i = 0; i < size_; ++i) out.row(perm[i]) = Y.row(i);  // R = P^T L
  return out;
}

}  // namespace gpis::solvers
