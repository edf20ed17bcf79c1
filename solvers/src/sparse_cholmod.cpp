#include "gpis/solvers/sparse_cholmod.h"

#include <cholmod.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <vector>

#include "gpis/error.h"
#include "gpis/solvers/gram.h"
#include "lapack.h"
#include "cholmod_common.h"
#include "solver_common.h"

namespace gpis::solvers {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Sparse = Eigen::SparseMatrix<double>;
using Long = SuiteSparse_long;

using detail::seconds_since;
const auto status_name = detail::cholmod_status_name;

namespace {

std::string human_bytes(double bytes) {
  std::ostringstream s;
  s.precision(3);
  if (bytes >= 1e9) s << bytes / 1e9 << " GB";
  else if (bytes >= 1e6) s << bytes / 1e6 << " MB";
  else s << bytes / 1e3 << " kB";
  return s.str();
}

// Sets OpenBLAS' thread count (CHOLMOD's supernodal kernels call BLAS) for the
// lifetime of the object, then restores it.

// A cholmod_dense header over an Eigen matrix (no copy).
cholmod_dense dense_view(MatrixXd& M) {
  cholmod_dense d{};
  d.nrow = static_cast<size_t>(M.rows());
  d.ncol = static_cast<size_t>(M.cols());
  d.nzmax = d.nrow * d.ncol;
  d.d = d.nrow;
  d.x = M.data();
  d.z = nullptr;
  d.xtype = CHOLMOD_REAL;
  d.dtype = CHOLMOD_DOUBLE;
  return d;
}

}  // namespace

// ------------------------------------------------------------------ state
struct SparseCholmod::Impl {
  cholmod_common common{};
  cholmod_factor* L = nullptr;
  Index n_total = 0;        // factor dimension: active observations + reserved capacity
  Index reserved_end = 0;   // original indices [size, reserved_end) are reserved identity rows
  double jitter = 0;
  std::vector<Long> pinv;   // pinv[original index] = position in the factor's order
  Sparse A_lower;           // pattern (and values) of A, original order, lower triangle
  // Columns added by add_observations since A_lower was last rebuilt: (first, N x m block).
  std::vector<std::pair<Index, Sparse>> pending;
  // The factor covers observations [0, factor_size); a bordered update appends the
  // K observations [factor_size, size) as the block [L 0; W^T L_S]:
  Index factor_size = 0;
  std::vector<Index> border_rows;  // the rows (factor order, sorted) where W can be nonzero
  MatrixXd border_W;  // border_rows x K: L^{-1} P A(covered, border) on those rows
  MatrixXd border_L;  // K x K lower: Cholesky factor of the Schur complement A_BB - W^T W
  Index border() const { return border_L.rows(); }
  void clear_border() {
    border_rows.clear();
    border_W.resize(0, 0);
    border_L.resize(0, 0);
  }
  // The supernodal tree, for sparse forward solves (built on first use per factor), and the
  // factor's entries over all supernodes (rows x columns of each block; reach_share's denominator).
  std::vector<Index> super_of_col, super_parent;
  double super_entries = 0.0;
  // W = L^{-1} P B for the sparse B (covered rows) on the supernodal factor, on the rows
  // where it can be nonzero only; see the definition.
  void forward_sparse(const Sparse& B, std::vector<Index>& rows, MatrixXd& W);
  void ensure_supernodal_tree();

  Impl() {
    cholmod_l_start(&common);
    common.print = 0;  // CHOLMOD's own messages are turned into summaries here
    common.error_handler = nullptr;
    common.supernodal = CHOLMOD_SUPERNODAL;
  }
  ~Impl() {
    free_factor();
    cholmod_l_finish(&common);
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  void free_factor() {
    if (L) cholmod_l_free_factor(&L, &common);
    L = nullptr;
    super_of_col.clear();
    super_parent.clear();
    super_entries = 0.0;
  }

  // The pattern of A with the pending columns merged in.
  const Sparse& pattern() {
    if (pending.empty()) return A_lower;
    const Index N = pending.back().first + pending.back().second.cols();
    std::vector<Eigen::Triplet<double>> t;
    t.reserve(static_cast<size_t>(A_lower.nonZeros()));
    for (Index j = 0; j < A_lower.outerSize(); ++j)
      for (Sparse::InnerIterator it(A_lower, j); it; ++it) t.emplace_back(it.row(), j, it.value());
    for (const auto& [first, C] : pending) {
      for (Index c = 0; c < C.cols(); ++c) {
        const Index k = first + c;
        for (Sparse::InnerIterator it(C, c); it; ++it) {
          if (it.row() >= k) t.emplace_back(it.row(), k, it.value());   // lower part of the new column
          else if (it.row() < first) t.emplace_back(k, it.row(), it.value());  // new row of an old column
        }
      }
    }
    Sparse merged(N, N);
    merged.setFromTriplets(t.begin(), t.end());
    A_lower = std::move(merged);
    pending.clear();
    return A_lower;
  }

  // ---- the factor as panels (supernodes, or single columns of a simplicial LL'),
  // what the Takahashi recursion walks.
  struct Panel {
    Index first = 0, ncols = 0, nrows = 0;
    const Long* rows = nullptr;  // nrows sorted row indices; the first ncols are the panel's columns
    const double* values = nullptr;  // nrows x ncols, column-major
    size_t z_offset = 0;
  };
  struct SelectedInverse {
    std::vector<Panel> panels;
    std::vector<Index> col_panel;  // column -> panel
    std::vector<double> z;         // Z in the panels' layout
    cholmod_factor* simplicial = nullptr;  // owned copy when the factor was not supernodal
    cholmod_common* common = nullptr;
    SelectedInverse() = default;
    SelectedInverse(const SelectedInverse&) = delete;
    SelectedInverse& operator=(const SelectedInverse&) = delete;
    ~SelectedInverse() {
      if (simplicial) cholmod_l_free_factor(&simplicial, common);
    }
    // Z(a, b) for a >= b in the factor's order; a must be in the pattern of column b.
    double at(Index a, Index b) const {
      const Panel& p = panels[static_cast<size_t>(col_panel[static_cast<size_t>(b)])];
      const Long* begin = p.rows + (b - p.first);
      const Long* end = p.rows + p.nrows;
      const Long* hit = std::lower_bound(begin, end, static_cast<Long>(a));
      if (hit == end || *hit != a) throw numerical_error("sparse back end: entry outside the factor's pattern");
      return z[p.z_offset + static_cast<size_t>((hit - p.rows) + (b - p.first) * p.nrows)];
    }
  };
  void selected_inverse(SelectedInverse& S);

  // B^T A^{-1} B = V1^T V1 + V2^T V2 with V1 = D^{-1/2} L^{-1} P B_1 (n_total rows) and
  // V2 = L_S^{-1} (B_2 - W^T V1) (K rows, none without a border); visit(c0, V1, V2) per
  // chunk of columns starting at c0, rows). With quadratic_only (the caller reads V1^T V1
  // or scatters V1 by `rows`) a mostly zero B_1 is solved on its reach only: V1 then
  // holds just the rows (factor order) where it can be nonzero, and rows points at
  // their list; otherwise rows is null and V1 has all n_total rows.
  template <class Visit>
  void whitened(const MatrixXd& B, Visit visit, bool quadratic_only = false);
  // The reach path of whitened() for B = [B1; B2] with B1 sparse (covered rows), in
  // chunks of kReachChunk columns.
  static constexpr Index kReachChunk = 128;  // the reach of 128 compact-kernel columns: ~2e4 of 1e5 rows
  template <class Visit>
  void whitened_sparse(const Sparse& B1, const MatrixXd& B2, Visit visit);
  // The factor's entries the reach path touches for B1's columns (covered rows), per column, over
  // all of the factor's entries (what CHOLMOD's dense supernodal solve touches per column): the
  // mean over the columns of the entries of the supernodes on each column's reach.
  double reach_share(const Sparse& B1);
  // Whether the reach path pays: a supernodal factor and a reach share of at most
  // reach_share_max (SolverOptions, which says why its default is 0.2).
  double reach_share_max = 0.2;
  bool reach_pays(const Sparse& B1) {
    return L->is_super && B1.cols() > 0 && reach_share_max > 0.0 &&
           (reach_share_max >= 1.0 || reach_share(B1) <= reach_share_max);
  }
  // B^T A^{-1} B for B = [B1; B2] on the reach path (a supernodal factor).
  MatrixXd inverse_quadratic_sparse(const Sparse& B1, const MatrixXd& B2);
  // P^T L^{-T} D^{-1/2} V: the adjoint of V1's map, the covered rows.
  MatrixXd unwhiten(MatrixXd V);

  // Entries of A^{-1} in the original order: the Takahashi recursion on the kept
  // factor, corrected by the border by the block inverse
  //   A^{-1} = [A11^{-1} + M S^{-1} M^T, -M S^{-1}; -S^{-1} M^T, S^{-1}], M = A11^{-1} A12.
  struct InverseEntries {
    SelectedInverse base;
    const std::vector<Long>* pinv = nullptr;
    Index covered = 0;
    MatrixXd Ut;    // K x covered: (M L_S^{-T})^T, so (M S^{-1} M^T)(a, b) = Ut_a . Ut_b
    MatrixXd Tt;    // K x covered: (M S^{-1})^T
    MatrixXd Sinv;  // K x K
    double at(Index a, Index b) const {
      if (a < b) std::swap(a, b);
      if (a < covered) {
        const Index pa = (*pinv)[static_cast<size_t>(a)], pb = (*pinv)[static_cast<size_t>(b)];
        double z = base.at(std::max(pa, pb), std::min(pa, pb));
        if (Ut.rows() > 0) z += Ut.col(a).dot(Ut.col(b));
        return z;
      }
      if (b < covered) return -Tt(a - covered, b);
      return Sinv(a - covered, b - covered);
    }
  };
  void inverse_entries(InverseEntries& E);
};

// Z = A^{-1} on the pattern of L + L^T by the Takahashi recursion, panel by panel
// from the last. For a panel with columns J and rows R below them (L_JJ, L_RJ):
//   Z_RJ = -Z_RR L_RJ L_JJ^{-1},      Z_JJ = L_JJ^{-T} (L_JJ^{-1} - L_RJ^T Z_RJ),
// from Z L = L^{-T} (block R,J) and L^T Z = L^{-1} (block J,J). Z_RR lies inside the
// pattern already computed because R is a clique of the filled graph (the same
// recursion as GPstuff's spinv, here on supernodes with dense blocks).
void SparseCholmod::Impl::selected_inverse(SelectedInverse& S) {
  S.common = &common;
  const cholmod_factor* F = L;
  if (L->is_super) {
    const Long* super = static_cast<const Long*>(L->super);
    const Long* pi = static_cast<const Long*>(L->pi);
    const Long* px = static_cast<const Long*>(L->px);
    const Long* s = static_cast<const Long*>(L->s);
    const double* x = static_cast<const double*>(L->x);
    S.panels.resize(L->nsuper);
    for (size_t k = 0; k < L->nsuper; ++k) {
      Panel& p = S.panels[k];
      p.first = super[k];
      p.ncols = super[k + 1] - super[k];
      p.nrows = pi[k + 1] - pi[k];
      p.rows = s + pi[k];
      p.values = x + px[k];
    }
  } else {
    S.simplicial = cholmod_l_copy_factor(L, &common);
    if (!S.simplicial ||
        !cholmod_l_change_factor(CHOLMOD_REAL, true, false, true, true, S.simplicial, &common))
      throw numerical_error(std::string("sparse back end: cannot convert the factor to LL' (") +
                            status_name(common.status) + ")");
    F = S.simplicial;
    const Long* lp = static_cast<const Long*>(F->p);
    const Long* li = static_cast<const Long*>(F->i);
    const Long* lnz = static_cast<const Long*>(F->nz);
    const double* lx = static_cast<const double*>(F->x);
    S.panels.resize(F->n);
    for (size_t j = 0; j < F->n; ++j) {
      Panel& p = S.panels[j];
      p.first = static_cast<Index>(j);
      p.ncols = 1;
      p.nrows = lnz[j];
      p.rows = li + lp[j];
      p.values = lx + lp[j];
    }
  }
  const Index N = static_cast<Index>(F->n);
  S.col_panel.assign(static_cast<size_t>(N), 0);
  size_t total = 0;
  for (size_t k = 0; k < S.panels.size(); ++k) {
    Panel& p = S.panels[k];
    for (Index j = 0; j < p.ncols; ++j) S.col_panel[static_cast<size_t>(p.first + j)] = static_cast<Index>(k);
    for (Index r = 0; r < p.nrows; ++r) {
      if ((r < p.ncols && p.rows[r] != p.first + r) || (r > 0 && p.rows[r] <= p.rows[r - 1]))
        throw numerical_error("sparse back end: factor rows are not sorted (internal error)");
    }
    p.z_offset = total;
    total += static_cast<size_t>(p.nrows * p.ncols);
  }
  S.z.assign(total, 0.0);

  std::vector<Index> position;  // position of R's rows in another panel's row list
  for (size_t k = S.panels.size(); k-- > 0;) {
    const Panel& p = S.panels[k];
    const Index c = p.ncols, r = p.nrows - c;
    const Eigen::Map<const MatrixXd> Lp(p.values, p.nrows, c);
    const MatrixXd Ljj = Lp.topRows(c);
    Eigen::Map<MatrixXd> Zp(S.z.data() + p.z_offset, p.nrows, c);
    MatrixXd Linv = MatrixXd::Identity(c, c);
    Ljj.triangularView<Eigen::Lower>().solveInPlace(Linv);
    if (r == 0) {
      Zp = Linv.transpose() * Linv;
      continue;
    }
    const Long* R = p.rows + c;
    // Gather Z_RR (lower triangle) run by run: the rows of R that fall in one panel t.
    MatrixXd Zrr(r, r);
    position.resize(static_cast<size_t>(r));
    for (Index q = 0; q < r;) {
      const Panel& t = S.panels[static_cast<size_t>(S.col_panel[static_cast<size_t>(R[q])])];
      Index u = R[q] - t.first;
      for (Index qq = q; qq < r; ++qq) {  // merge R[q..] into t's rows
        while (u < t.nrows && t.rows[u] < R[qq]) ++u;
        if (u == t.nrows || t.rows[u] != R[qq])
          throw numerical_error("sparse back end: Takahashi gather left the pattern (internal error)");
        position[static_cast<size_t>(qq)] = u;
      }
      Index q_end = q;
      while (q_end < r && R[q_end] < t.first + t.ncols) ++q_end;
      const double* zt = S.z.data() + t.z_offset;
      for (Index b = q; b < q_end; ++b) {
        const Index cb = R[b] - t.first;
        for (Index a = b; a < r; ++a) Zrr(a, b) = zt[position[static_cast<size_t>(a)] + cb * t.nrows];
      }
      q = q_end;
    }
    MatrixXd Y = Zrr.selfadjointView<Eigen::Lower>() * Lp.bottomRows(r);
    Ljj.triangularView<Eigen::Lower>().solveInPlace<Eigen::OnTheRight>(Y);  // Y L_JJ^{-1}
    Zp.bottomRows(r) = -Y;
    MatrixXd M = Linv;
    M.noalias() += Lp.bottomRows(r).transpose() * Y;  // L_JJ^{-1} - L_RJ^T Z_RJ
    Ljj.transpose().triangularView<Eigen::Upper>().solveInPlace(M);
    Zp.topRows(c) = 0.5 * (M + M.transpose());
  }
}

// ------------------------------------------------------------------ solver
SparseCholmod::SparseCholmod(const SolverOptions& options)
    : options_(options), capacity_(std::max(0, options.update_capacity)), impl_(std::make_unique<Impl>()) {
  if (!(options.reach_share_max >= 0.0 && options.reach_share_max <= 1.0))
    throw usage_error("sparse back end: reach_share_max must be in [0, 1], got " + std::to_string(options.reach_share_max));
  impl_->reach_share_max = options.reach_share_max;
  const std::string& o = options.ordering;
  ordering_ = o == "metis" ? Ordering::METIS : o == "auto" ? Ordering::Automatic : Ordering::AMD;
}
SparseCholmod::~SparseCholmod() = default;

Index SparseCholmod::update_capacity_left() const {
  if (!impl_->L) return 0;
  const Index left = update_method_ == UpdateMethod::RowAdd ? impl_->reserved_end - size_ : capacity_ - impl_->border();
  return std::max<Index>(0, left);
}

Summary SparseCholmod::compute(const CovarianceSource& A) {
  const auto start = std::chrono::steady_clock::now();
  BlasThreads threads(options_.threads);
  Impl& m = *impl_;
  m.free_factor();
  m.pending.clear();
  m.clear_border();
  summary_ = Summary{};
  stats_ = Stats{};
  size_ = A.size();
  const Index n = size_;
  auto fail = [&](TerminationType t, const std::string& message) {
    m.free_factor();
    summary_.termination = t;
    summary_.message = "sparse back end: " + message;
    summary_.seconds = seconds_since(start);
    summary_.peak_memory_bytes = peak_memory_bytes();
    return summary_;
  };
  if (n == 0) return fail(TerminationType::FATAL_ERROR, "no observations");
  const std::string& on = options_.ordering;
  if (on != "amd" && on != "metis" && on != "auto")
    return fail(TerminationType::FATAL_ERROR, "--ordering must be amd, metis or auto (got '" + on + "')");
  const double available = static_cast<double>(available_memory_bytes());
  std::ostringstream warn;
  if (!A.has_compact_support()) {
    const double dense_bytes = 8.0 * static_cast<double>(n) * static_cast<double>(n);
    if (available > 0 && 2 * dense_bytes > available)
      return fail(TerminationType::FAILURE,
                  "the covariance has no compact support (use a wendland kernel and value observations), and "
                  "assembling it densely needs " + human_bytes(2 * dense_bytes) + " with " +
                  human_bytes(available) + " available");
    warn << "; warning: the covariance has no compact support, assembled densely (O(n^2))";
  }

  // ---- assemble
  const auto t_assemble = std::chrono::steady_clock::now();
  Sparse& Al = m.A_lower;
  try {
    A.assemble_sparse_lower(Al);
  } catch (const Error& e) {
    return fail(TerminationType::FATAL_ERROR, std::string("sparse assembly failed: ") + e.what());
  }
  Al.makeCompressed();
  stats_.assemble_seconds = seconds_since(t_assemble);
  // The stop hook between the stages (CHOLMOD's own calls cannot be interrupted).
  const auto poll = [&] {
    try {
      poll_cancelled("sparse back end");
    } catch (...) {
      m.free_factor();
      throw;
    }
  };
  poll();
  if (Al.rows() != n || Al.cols() != n) return fail(TerminationType::FATAL_ERROR, "sparse assembly has the wrong size");
  const Index nnz = Al.nonZeros();
  double diag_sum = 0;
  for (Index j = 0; j < n; ++j) {
    const int p = Al.outerIndexPtr()[j];
    const bool has_diag = p < Al.outerIndexPtr()[j + 1] && Al.innerIndexPtr()[p] == j;
    const double d = has_diag ? Al.valuePtr()[p] : 0.0;
    if (!(d > 0) || !std::isfinite(d))
      return fail(TerminationType::FAILURE, "covariance diagonal entry " + std::to_string(j) +
                                                " is not positive and finite (check noise and hyperparameters)");
    diag_sum += d;
  }
  const double scale = diag_sum / static_cast<double>(n);

  // ---- CHOLMOD copy of A (+) I_reserve, lower triangle (stype -1); identity rows are
  // reserved only for row-adds (a bordered update needs none)
  const Index reserve = update_method_ == UpdateMethod::RowAdd ? capacity_ : 0;
  const Index N = n + reserve;
  m.n_total = N;
  m.factor_size = n;
  m.reserved_end = N;
  cholmod_sparse* S = cholmod_l_allocate_sparse(static_cast<size_t>(N), static_cast<size_t>(N),
                                                static_cast<size_t>(nnz + reserve), true, true, -1,
                                                CHOLMOD_REAL, &m.common);
  if (!S) return fail(TerminationType::FAILURE, std::string("cannot allocate the sparse matrix (") +
                                                     status_name(m.common.status) + ")");
  struct SparseGuard {
    cholmod_sparse*& S;
    cholmod_common& c;
    ~SparseGuard() { cholmod_l_free_sparse(&S, &c); }
  } guard{S, m.common};
  Long* sp = static_cast<Long*>(S->p);
  Long* si = static_cast<Long*>(S->i);
  double* sx = static_cast<double*>(S->x);
  for (Index j = 0; j <= n; ++j) sp[j] = Al.outerIndexPtr()[j];
  for (Index e = 0; e < nnz; ++e) {
    si[e] = Al.innerIndexPtr()[e];
    sx[e] = Al.valuePtr()[e];
  }
  for (Index j = n; j < N; ++j) {
    si[sp[j]] = j;
    sx[sp[j]] = 1.0;
    sp[j + 1] = sp[j] + 1;
  }

  // ---- analyse: fill-reducing ordering of A, reserved rows last
  const auto t_analyse = std::chrono::steady_clock::now();
  cholmod_common& c = m.common;
  c.nmethods = ordering_ == Ordering::Automatic ? 0 : 1;
  c.method[0].ordering = ordering_ == Ordering::METIS ? CHOLMOD_METIS : CHOLMOD_AMD;
  c.postorder = true;
  cholmod_sparse Sa = *S;  // header of the leading n x n block (the reserved columns follow it)
  Sa.nrow = Sa.ncol = static_cast<size_t>(n);
  m.L = cholmod_l_analyze(&Sa, &c);
  if (!m.L || c.status < CHOLMOD_OK)
    return fail(TerminationType::FAILURE, std::string("cholmod_analyze failed (") + status_name(c.status) + ")");
  stats_.ordering = c.method[c.selected].ordering == CHOLMOD_METIS ? "METIS"
                    : c.method[c.selected].ordering == CHOLMOD_NESDIS ? "NESDIS"
                                                                      : "AMD";
  if (reserve > 0) {
    std::vector<Long> perm(static_cast<size_t>(N));
    const Long* Pa = static_cast<const Long*>(m.L->Perm);
    for (Index k = 0; k < n; ++k) perm[static_cast<size_t>(k)] = Pa[k];
    for (Index k = n; k < N; ++k) perm[static_cast<size_t>(k)] = k;
    m.free_factor();
    const int saved_nmethods = c.nmethods, saved_ordering = c.method[0].ordering;
    c.nmethods = 1;
    c.method[0].ordering = CHOLMOD_GIVEN;
    c.postorder = false;  // keep the reserved rows last
    m.L = cholmod_l_analyze_p(S, perm.data(), nullptr, 0, &c);
    c.nmethods = saved_nmethods;
    c.method[0].ordering = saved_ordering;
    c.postorder = true;
    if (!m.L || c.status < CHOLMOD_OK)
      return fail(TerminationType::FAILURE, std::string("cholmod_analyze_p failed (") + status_name(c.status) + ")");
  }
  stats_.analyse_seconds = seconds_since(t_analyse);
  poll();
  stats_.nnz_A = static_cast<double>(nnz);
  stats_.nnz_L = c.lnz;
  stats_.flops = c.fl;
  stats_.factor_bytes = 8.0 * static_cast<double>(std::max<size_t>(m.L->xsize, static_cast<size_t>(c.lnz))) +
                        8.0 * static_cast<double>(m.L->ssize);
  {
    const Long* P = static_cast<const Long*>(m.L->Perm);
    m.pinv.assign(static_cast<size_t>(N), 0);
    for (Index k = 0; k < N; ++k) m.pinv[static_cast<size_t>(P[k])] = k;
  }

  // ---- cost warnings and the memory guard
  const double nd = static_cast<double>(n);
  const double neighbours = (2.0 * static_cast<double>(nnz) - nd) / nd;  // per row, itself included
  if (nnz == n && n > 1)
    warn << "; warning: the support radius makes K diagonal (no two observations within it): the observations "
            "are independent and the GP reverts to its prior mean between them; widen the support";
  else if (n > 1 && neighbours > 0.25 * nd)
    warn << "; warning: K is nearly dense (" << static_cast<int>(100 * neighbours / nd + 0.5)
         << "% of entries nonzero, nnz = " << 2 * nnz - n << "): the sparse factor costs " << stats_.flops
         << " flops and " << human_bytes(stats_.factor_bytes) << "; the dense back end (" << nd * nd * nd / 3
         << " flops) suits this support better";
  else if (n > 500 && stats_.nnz_L > 0.25 * nd * (nd + 1) / 2)
    warn << "; warning: the factor fills in to " << static_cast<int>(100 * stats_.nnz_L / (nd * (nd + 1) / 2) + 0.5)
         << "% of a dense triangle (" << stats_.flops << " flops, " << human_bytes(stats_.factor_bytes) << ")";
  const double need = stats_.factor_bytes + 16.0 * static_cast<double>(N);
  if (available > 0 && need > 0.9 * available) {
    std::ostringstream msg;
    msg << "the factor would need " << human_bytes(need) << " (nnz(L) = " << stats_.nnz_L << ", " << stats_.flops
        << " flops) with " << human_bytes(available) << " available: refused; reduce the support radius";
    return fail(TerminationType::FAILURE, msg.str());
  }

  // ---- factorise, with reported jitter escalation (added to the first n diagonal entries)
  const auto t_factor = std::chrono::steady_clock::now();
  double jitter = 0, eps = options_.jitter_initial;
  int status = CHOLMOD_OK;
  for (int attempt = 0;; ++attempt) {
    if (attempt > 0) {
      const double next = eps * scale;
      for (Index j = 0; j < n; ++j) sx[sp[j]] += next - jitter;
      jitter = next;
      eps *= 10;
      poll();
    }
    cholmod_l_factorize(S, m.L, &c);
    status = c.status;
    summary_.jitter_attempts = attempt;
    if (status == CHOLMOD_OK && m.L->minor == static_cast<size_t>(N)) break;
    if (status != CHOLMOD_NOT_POSDEF || eps > options_.jitter_max * (1 + 1e-12)) break;
  }
  stats_.factorise_seconds = seconds_since(t_factor);
  // Built now, not on first use: the const prediction methods may then run on several threads.
  if (status == CHOLMOD_OK && m.L->is_super && m.L->minor == static_cast<size_t>(N)) m.ensure_supernodal_tree();
  m.jitter = jitter;
  summary_.jitter = jitter;
  summary_.iterations = 1;
  if (status != CHOLMOD_OK || m.L->minor != static_cast<size_t>(N)) {
    std::ostringstream msg;
    if (status == CHOLMOD_NOT_POSDEF || status == CHOLMOD_OK)
      msg << "covariance is not positive definite (" << status_name(status) << " at column " << m.L->minor
          << " of " << N << ") even after jitter " << jitter << " = " << jitter / scale
          << " x mean diagonal (the allowed maximum is " << options_.jitter_max << ")";
    else
      msg << "cholmod_factorize failed (" << status_name(status) << ")";
    return fail(TerminationType::FAILURE, msg.str());
  }
  std::ostringstream msg;
  msg << "sparse CHOLMOD supernodal LL' of " << n << " x " << n << " (" << stats_.ordering << " ordering";
  if (capacity_ > 0)
    msg << ", room for " << capacity_ << " added observations ("
        << (update_method_ == UpdateMethod::RowAdd ? "row-add" : "bordered") << ")";
  msg << "): nnz(A) = " << 2 * nnz - n << " (" << neighbours << " per row), nnz(L) = " << stats_.nnz_L << ", "
      << stats_.flops << " flops, factor " << human_bytes(stats_.factor_bytes) << "; assemble "
      << stats_.assemble_seconds << " s, analyse " << stats_.analyse_seconds << " s, factorise "
      << stats_.factorise_seconds << " s";
  if (summary_.jitter_attempts > 0)
    msg << "; jitter " << jitter << " (" << jitter / scale << " x mean diagonal) added after "
        << summary_.jitter_attempts << " escalation step(s)";
  msg << warn.str();
  summary_.termination = TerminationType::SUCCESS;
  summary_.message = msg.str();
  summary_.seconds = seconds_since(start);
  summary_.peak_memory_bytes = peak_memory_bytes();
  return summary_;
}

void SparseCholmod::require_factor(const char* what) const {
  detail::require_computed(impl_->L && summary_.ok(), "sparse", what);
}

namespace {
// 1 / sqrt(D) of a simplicial LDL' factor (after row-adds): D is each column's first entry.
VectorXd inverse_sqrt_d(const cholmod_factor* L) {
  const Long* lp = static_cast<const Long*>(L->p);
  const double* lx = static_cast<const double*>(L->x);
  VectorXd out(static_cast<Index>(L->n));
  for (Index k = 0; k < out.size(); ++k) out[k] = 1.0 / std::sqrt(lx[lp[k]]);
  return out;
}

// V = D^{-1/2} L^{-1} P B (so B^T A^{-1} B = V^T V), for the columns of B in chunks.
template <class Visit>
void whitened_chunks(const cholmod_factor* Lc, Index n_total, const MatrixXd& B, Visit visit) {
  cholmod_factor* L = const_cast<cholmod_factor*>(Lc);  // CHOLMOD's solve does not modify L
  detail::OwnCholmodCommon own;  // callers on several threads each get their own
  cholmod_common* c = &own.c;
  constexpr Index kChunk = 256;
  const VectorXd inv_sqrt_d = L->is_ll ? VectorXd() : inverse_sqrt_d(L);
  for (Index c0 = 0; c0 < B.cols(); c0 += kChunk) {
    const Index len = std::min(kChunk, B.cols() - c0);
    MatrixXd padded = MatrixXd::Zero(n_total, len);
    padded.topRows(B.rows()) = B.middleCols(c0, len);
    cholmod_dense b = dense_view(padded);
    cholmod_dense* pb = cholmod_l_solve(CHOLMOD_P, L, &b, c);
    cholmod_dense* v = pb ? cholmod_l_solve(CHOLMOD_L, L, pb, c) : nullptr;
    if (pb) cholmod_l_free_dense(&pb, c);
    if (!v) throw numerical_error(std::string("sparse back end: cholmod_solve failed (") + status_name(c->status) + ")");
    Eigen::Map<MatrixXd> V(static_cast<double*>(v->x), n_total, len);
    if (!L->is_ll) V = inv_sqrt_d.asDiagonal() * V;
    visit(c0, V);
    cholmod_l_free_dense(&v, c);
  }
}
}  // namespace

template <class Visit>
void SparseCholmod::Impl::whitened(const MatrixXd& B, Visit visit, bool quadratic_only) {
  const Index K = border();
  if (quadratic_only && L->is_super) {
    const Sparse B1 = B.topRows(factor_size).sparseView();
    if (reach_pays(B1)) {
      whitened_sparse(B1, B.bottomRows(K), visit);
      return;
    }
  }
  whitened_chunks(L, n_total, B.topRows(factor_size), [&](Index c0, const Eigen::Map<MatrixXd>& V1) {
    MatrixXd V2 = B.block(factor_size, c0, K, V1.cols());
    if (K > 0) {
      V2.noalias() -= border_W.transpose() * V1(border_rows, Eigen::all);
      border_L.triangularView<Eigen::Lower>().solveInPlace(V2);
    }
    visit(c0, V1, V2, static_cast<const std::vector<Index>*>(nullptr));
  });
}

template <class Visit>
void SparseCholmod::Impl::whitened_sparse(const Sparse& B1, const MatrixXd& B2, Visit visit) {
  const Index K = border();
  std::vector<Index> rows;
  MatrixXd V1;
  for (Index c0 = 0; c0 < B1.cols(); c0 += kReachChunk) {
    const Index len = std::min(kReachChunk, B1.cols() - c0);
    forward_sparse(B1.middleCols(c0, len), rows, V1);
    MatrixXd V2 = B2.middleCols(c0, len);
    if (K > 0) {  // V1 on the border's rows (both row lists are sorted)
      MatrixXd G = MatrixXd::Zero(static_cast<Index>(border_rows.size()), len);
      size_t u = 0;
      for (size_t q = 0; q < border_rows.size(); ++q) {
        while (u < rows.size() && rows[u] < border_rows[q]) ++u;
        if (u < rows.size() && rows[u] == border_rows[q]) G.row(static_cast<Index>(q)) = V1.row(static_cast<Index>(u));
      }
      V2.noalias() -= border_W.transpose() * G;
      border_L.triangularView<Eigen::Lower>().solveInPlace(V2);
    }
    visit(c0, V1, V2, &rows);
  }
}

MatrixXd SparseCholmod::Impl::unwhiten(MatrixXd V) {
  if (!L->is_ll) V = inverse_sqrt_d(L).asDiagonal() * V;
  cholmod_dense v = dense_view(V);
  detail::OwnCholmodCommon own;
  cholmod_dense* y = cholmod_l_solve(CHOLMOD_Lt, L, &v, &own.c);
  cholmod_dense* x = y ? cholmod_l_solve(CHOLMOD_Pt, L, y, &own.c) : nullptr;
  if (y) cholmod_l_free_dense(&y, &own.c);
  if (!x) throw numerical_error(std::string("sparse back end: cholmod_solve failed (") + status_name(own.c.status) + ")");
  MatrixXd X = Eigen::Map<const MatrixXd>(static_cast<const double*>(x->x), n_total, V.cols()).topRows(factor_size);
  cholmod_l_free_dense(&x, &own.c);
  return X;
}

void SparseCholmod::Impl::inverse_entries(InverseEntries& E) {
  selected_inverse(E.base);
  E.pinv = &pinv;
  E.covered = factor_size;
  const Index K = border();
  if (K == 0) return;
  MatrixXd W = MatrixXd::Zero(n_total, K);
  W(border_rows, Eigen::all) = border_W;
  const MatrixXd M = unwhiten(std::move(W));  // A11^{-1} A12, covered x K
  E.Ut = border_L.triangularView<Eigen::Lower>().solve(M.transpose());
  E.Tt = border_L.transpose().triangularView<Eigen::Upper>().solve(E.Ut);
  MatrixXd Linv = MatrixXd::Identity(K, K);
  border_L.triangularView<Eigen::Lower>().solveInPlace(Linv);
  E.Sinv = Linv.transpose() * Linv;
}

MatrixXd SparseCholmod::solve(const MatrixXd& B) const {
  require_factor("solve");
  if (B.rows() != size_) throw usage_error("sparse back end: right-hand side has the wrong number of rows");
  if (B.cols() == 0) return B;
  Impl& m = *impl_;
  if (m.border() > 0) {  // forward through [L 0; W^T L_S], then back through its transpose
    const Index nf = m.factor_size, K = m.border();
    MatrixXd X(size_, B.cols());
    m.whitened(B, [&](Index c0, const auto& V1, const MatrixXd& V2, const std::vector<Index>*) {
      const MatrixXd X2 = m.border_L.transpose().triangularView<Eigen::Upper>().solve(V2);
      MatrixXd R = V1;
      R(m.border_rows, Eigen::all) -= m.border_W * X2;
      X.block(0, c0, nf, V1.cols()) = m.unwhiten(std::move(R));
      X.block(nf, c0, K, V1.cols()) = X2;
    });
    return X;
  }
  MatrixXd padded = MatrixXd::Zero(m.n_total, B.cols());
  padded.topRows(size_) = B;
  cholmod_dense b = dense_view(padded);
  detail::OwnCholmodCommon own;  // solves on several threads (column blocks of shared shapes)
  cholmod_dense* x = cholmod_l_solve(CHOLMOD_A, m.L, &b, &own.c);
  if (!x) throw numerical_error(std::string("sparse back end: cholmod_solve failed (") + status_name(own.c.status) + ")");
  MatrixXd X = Eigen::Map<const MatrixXd>(static_cast<const double*>(x->x), m.n_total, B.cols()).topRows(size_);
  cholmod_l_free_dense(&x, &own.c);
  return X;
}

namespace {
// The columns of C's blocks (consecutive groups of `block`) with a nonzero entry. A query with no
// observation in a compact kernel's support has a zero block: its rows and columns of
// C^T A^{-1} C are zero, so the prediction keeps its prior there and solves only the others.
std::vector<Index> nonzero_blocks(const Sparse& C, int block) {
  std::vector<Index> kept;
  for (Index g = 0; g + block <= C.cols(); g += block) {
    bool any = false;
    for (Index j = g; j < g + block && !any; ++j) any = static_cast<bool>(Sparse::InnerIterator(C, j));
    if (any)
      for (Index j = g; j < g + block; ++j) kept.push_back(j);
  }
  return kept;
}

}  // namespace

MatrixXd SparseCholmod::Impl::inverse_quadratic_sparse(const Sparse& B1, const MatrixXd& B2) {
  // Q = V^T V with V = [V1; V2], each chunk's V1 solved on its reach. V keeps only the union
  // of the reaches' rows (outside it V1 is zero), so the product costs |union| m^2, not n m^2.
  // The chunks are independent: one per thread (each chunk's result is the same on any count).
  const Index m = B1.cols(), K = border(), chunks = (m + kReachChunk - 1) / kReachChunk;
  std::vector<std::vector<Index>> chunk_rows(static_cast<size_t>(chunks));
  std::vector<MatrixXd> chunk_V1(static_cast<size_t>(chunks));
  MatrixXd V2(K, m);
  ensure_supernodal_tree();
  std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 1)
  for (Index c = 0; c < chunks; ++c) {
    try {
      const Index c0 = c * kReachChunk, len = std::min(kReachChunk, m - c0);
      whitened_sparse(B1.middleCols(c0, len), B2.middleCols(c0, len),
                      [&](Index, const MatrixXd& V1, const MatrixXd& V2c, const std::vector<Index>* rows) {
                        chunk_rows[static_cast<size_t>(c)] = *rows;
                        chunk_V1[static_cast<size_t>(c)] = V1;
                        V2.middleCols(c0, len) = V2c;
                      });
    } catch (...) {
#pragma omp critical(gpis_sparse_reach_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  std::vector<Index> slot(static_cast<size_t>(n_total), -1);
  Index used = 0;
  for (const auto& rows : chunk_rows)
    for (Index r : rows)
      if (slot[static_cast<size_t>(r)] < 0) slot[static_cast<size_t>(r)] = used++;
  MatrixXd V = MatrixXd::Zero(used + K, m);
  Index c0 = 0;
  for (size_t c = 0; c < chunk_rows.size(); ++c) {
    const auto& rows = chunk_rows[c];
    for (size_t q = 0; q < rows.size(); ++q)
      V.block(slot[static_cast<size_t>(rows[q])], c0, 1, chunk_V1[c].cols()) = chunk_V1[c].row(static_cast<Index>(q));
    c0 += chunk_V1[c].cols();
  }
  V.bottomRows(K) = V2;
  return gram_of_columns(V);
}

MatrixXd SparseCholmod::inverse_quadratic(const MatrixXd& B) const {
  require_factor("inverse_quadratic");
  if (B.rows() != size_) throw usage_error("sparse back end: right-hand side has the wrong number of rows");
  Impl& im = *impl_;
  const Index nf = im.factor_size, K = im.border(), nt = im.n_total;
  if (im.L->is_super) {
    const Sparse B1 = B.topRows(nf).sparseView();
    if (im.reach_pays(B1)) return im.inverse_quadratic_sparse(B1, B.bottomRows(K));
  }
  const Index m = B.cols();
  MatrixXd V = MatrixXd::Zero(nt + K, m);
  im.whitened(B, [&](Index c0, const auto& V1, const MatrixXd& V2, const std::vector<Index>*) {
    V.block(0, c0, nt, V1.cols()) = V1;
    V.block(nt, c0, K, V1.cols()) = V2;
  });
  return gram_of_columns(V);
}

MatrixXd SparseCholmod::predictive_covariance_sparse(const Sparse& C, const MatrixXd& P) const {
  require_factor("predictive_covariance_sparse");
  if (C.rows() != size_) throw usage_error("sparse back end: cross covariance has the wrong number of rows");
  if (P.rows() != C.cols() || P.cols() != C.cols())
    throw usage_error("sparse back end: the prior covariance does not match the cross covariance");
  // Queries with no observation in the kernel's support: their prior stays (see nonzero_blocks).
  const std::vector<Index> kept = nonzero_blocks(C, 1);
  if (static_cast<Index>(kept.size()) < C.cols()) {
    MatrixXd out = P;
    if (!kept.empty()) out(kept, kept) = predictive_covariance_sparse(select_columns(C, kept), P(kept, kept));
    return out;
  }
  const Index nf = impl_->factor_size, K = impl_->border();
  // After row-adds (a simplicial factor), or where the reach is most of the factor (as
  // whitened() decides): the dense right-hand sides through CHOLMOD's supernodal solve.
  const Sparse C1 = C.topRows(nf);
  if (!impl_->reach_pays(C1)) return Solver::predictive_covariance_sparse(C, P);
  return P - impl_->inverse_quadratic_sparse(C1, MatrixXd(C.bottomRows(K)));
}

MatrixXd SparseCholmod::inverse_quadratic_blocks(const MatrixXd& B, int block) const {
  require_factor("inverse_quadratic_blocks");
  if (B.rows() != size_) throw usage_error("sparse back end: right-hand side has the wrong number of rows");
  if (block <= 0 || B.cols() % block != 0) throw usage_error("sparse back end: columns are not a whole number of blocks");
  MatrixXd out(block, B.cols());
  // Chunks hold whole blocks (whitened() splits at 128 columns on the reach path, 256 otherwise).
  const Index per = std::max<Index>(1, Impl::kReachChunk / block) * block;
  for (Index c0 = 0; c0 < B.cols(); c0 += per) {
    const Index len = std::min(per, B.cols() - c0);
    impl_->whitened(
        B.middleCols(c0, len),
        [&](Index s, const auto& V1, const MatrixXd& V2, const std::vector<Index>*) {
          for (Index g = 0; g < V1.cols(); g += block) {
            auto Q = out.middleCols(c0 + s + g, block);
            Q.noalias() = V1.middleCols(g, block).transpose() * V1.middleCols(g, block);
            Q.noalias() += V2.middleCols(g, block).transpose() * V2.middleCols(g, block);
          }
        },
        true);
  }
  return out;
}

MatrixXd SparseCholmod::predictive_covariance_blocks_sparse(const Sparse& C, const MatrixXd& P, int block) const {
  require_factor("predictive_covariance_blocks_sparse");
  if (C.rows() != size_) throw usage_error("sparse back end: cross covariance has the wrong number of rows");
  if (block <= 0 || C.cols() % block != 0 || P.rows() != block || P.cols() != C.cols())
    throw usage_error("sparse back end: columns are not a whole number of blocks");
  // Queries with no observation in the kernel's support: their prior blocks stay (nonzero_blocks).
  const std::vector<Index> kept = nonzero_blocks(C, block);
  if (static_cast<Index>(kept.size()) < C.cols()) {
    MatrixXd out = P;
    if (!kept.empty()) out(Eigen::all, kept) = predictive_covariance_blocks_sparse(select_columns(C, kept), P(Eigen::all, kept), block);
    return out;
  }
  // After row-adds (a simplicial factor), or where the reach is most of the factor: the dense
  // right-hand sides through CHOLMOD's supernodal solve (BLAS 3, ~3x faster per column here).
  const Index nf = impl_->factor_size, K = impl_->border();
  const Sparse C1 = C.topRows(nf);
  if (!impl_->reach_pays(C1))
    return Solver::predictive_covariance_blocks_sparse(C, P, block);
  const MatrixXd C2 = C.bottomRows(K);
  MatrixXd out = P;
  // Whole blocks per reach chunk: solve block-aligned column ranges.
  const Index per = std::max<Index>(1, Impl::kReachChunk / block) * block;
  for (Index c0 = 0; c0 < C.cols(); c0 += per) {
    const Index len = std::min(per, C.cols() - c0);
    impl_->whitened_sparse(C1.middleCols(c0, len), C2.middleCols(c0, len),
                           [&](Index, const MatrixXd& V1, const MatrixXd& V2, const std::vector<Index>*) {
                             for (Index g = 0; g < V1.cols(); g += block) {
                               auto Q = out.middleCols(c0 + g, block);
                               Q.noalias() -= V1.middleCols(g, block).transpose() * V1.middleCols(g, block);
                               Q.noalias() -= V2.middleCols(g, block).transpose() * V2.middleCols(g, block);
                             }
                           });
  }
  return out;
}

bool SparseCholmod::whiten(const Sparse& C, MatrixXd& V) const {
  require_factor("whiten");
  if (C.rows() != size_) throw usage_error("sparse back end: cross covariance has the wrong number of rows");
  Impl& im = *impl_;
  const Index nt = im.n_total, K = im.border();
  V = MatrixXd::Zero(nt + K, C.cols());
  const std::vector<Index> kept = nonzero_blocks(C, 1);  // zero columns stay zero
  if (kept.empty()) return true;
  const MatrixXd B = select_columns(C, kept);
  im.whitened(B, [&](Index c0, const auto& V1, const MatrixXd& V2, const std::vector<Index>* rows) {
    for (Index j = 0; j < V1.cols(); ++j) {
      const Index col = kept[static_cast<size_t>(c0 + j)];
      if (rows) {  // the reach path: V1 holds its rows only
        for (size_t q = 0; q < rows->size(); ++q) V((*rows)[q], col) = V1(static_cast<Index>(q), j);
      } else {
        V.block(0, col, nt, 1) = V1.col(j);
      }
      V.block(nt, col, K, 1) = V2.col(j);
    }
  }, true);  // the reach path where it pays (its V1 rows are listed)
  return true;
}

double SparseCholmod::log_determinant() const {
  require_factor("log_determinant");
  const cholmod_factor* L = impl_->L;
  double sum = 0;
  if (L->is_super) {
    const Long* super = static_cast<const Long*>(L->super);
    const Long* pi = static_cast<const Long*>(L->pi);
    const Long* px = static_cast<const Long*>(L->px);
    const double* x = static_cast<const double*>(L->x);
    for (size_t s = 0; s < L->nsuper; ++s) {
      const Long nrows = pi[s + 1] - pi[s], ncols = super[s + 1] - super[s];
      for (Long j = 0; j < ncols; ++j) sum += 2 * std::log(x[px[s] + j * nrows + j]);
    }
  } else {
    const Long* lp = static_cast<const Long*>(L->p);
    const double* lx = static_cast<const double*>(L->x);
    for (size_t j = 0; j < L->n; ++j) sum += (L->is_ll ? 2 : 1) * std::log(lx[lp[j]]);
  }
  // The reserved identity rows add log 1 = 0; the border adds log det S.
  for (Index k = 0; k < impl_->border(); ++k) sum += 2 * std::log(impl_->border_L(k, k));
  return sum;
}

Sparse SparseCholmod::selected_inverse() const {
  require_factor("selected_inverse");
  Impl::InverseEntries Z;
  impl_->inverse_entries(Z);
  const Index covered = impl_->factor_size;
  const Long* P = static_cast<const Long*>(impl_->L->Perm);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(Z.base.z.size());
  for (const auto& p : Z.base.panels)
    for (Index j = 0; j < p.ncols; ++j)
      for (Index r = j; r < p.nrows; ++r) {
        const Index a = P[p.rows[r]], b = P[p.first + j];
        if (a >= covered || b >= covered) continue;  // reserved rows
        double z = Z.base.z[p.z_offset + static_cast<size_t>(r + j * p.nrows)];
        if (Z.Ut.rows() > 0) z += Z.Ut.col(a).dot(Z.Ut.col(b));
        t.emplace_back(std::max(a, b), std::min(a, b), z);
      }
  if (impl_->border() > 0) {  // the added rows, on the pattern of A
    const Sparse& A = impl_->pattern();
    for (Index j = 0; j < A.outerSize(); ++j)
      for (Sparse::InnerIterator it(A, j); it; ++it)
        if (it.row() >= covered) t.emplace_back(it.row(), j, Z.at(it.row(), j));
  }
  Sparse out(size_, size_);
  out.setFromTriplets(t.begin(), t.end());
  return out;
}

VectorXd SparseCholmod::lml_gradient(const CovarianceSource& A, const VectorXd& alpha) const {
  require_factor("lml_gradient");
  if (alpha.size() != size_) throw usage_error("sparse back end: alpha has the wrong length");
  BlasThreads threads(options_.threads);
  Impl::InverseEntries Z;
  impl_->inverse_entries(Z);
  // W = alpha alpha^T - A^{-1} on the pattern of A (where dA/dtheta can be nonzero),
  // in the lower triangle; 1/2 tr(W dA/dtheta_p) is the gradient of eq. 6.
  Sparse W = impl_->pattern();
  for (Index j = 0; j < W.outerSize(); ++j)
    for (Sparse::InnerIterator it(W, j); it; ++it) it.valueRef() = alpha[it.row()] * alpha[j] - Z.at(it.row(), j);
  return 0.5 * A.contract_param_gradient_sparse(W);
}

Summary SparseCholmod::add_observations(const CovarianceSource& updated, Index new_count) {
  const auto start = std::chrono::steady_clock::now();
  require_factor("add_observations");
  Impl& m = *impl_;
  const Index n = size_, N = n + new_count;
  if (new_count < 0 || updated.size() != N)
    throw usage_error("sparse back end: add_observations expects the source with " + std::to_string(n) + " + " +
                      std::to_string(new_count) + " observations, got " + std::to_string(updated.size()));
  if (new_count == 0) return summary_;
  const Index K = m.border(), K_new = K + new_count;
  Summary memory;
  const bool too_big = update_method_ == UpdateMethod::Bordered &&
                       refuse_memory(8.0 * static_cast<double>(m.n_total) * static_cast<double>(3 * K_new),
                                     "the border of " + std::to_string(K_new) + " added observations", memory);
  // A bordered update extends a supernodal factor (not one that row-adds made simplicial).
  const bool not_super = update_method_ == UpdateMethod::Bordered && !m.L->is_super;
  if (new_count > update_capacity_left() || too_big || not_super) {
    const Index left = update_capacity_left();
    compute(updated);
    summary_.message = (too_big     ? memory.message
                        : not_super ? std::string("the factor is no longer supernodal (row-adds made it simplicial)")
                                    : "capacity for added observations exhausted (" + std::to_string(left) + " left, " +
                                          std::to_string(new_count) + " asked)") +
                       ": refitted; " + summary_.message;
    return summary_;
  }
  BlasThreads threads(options_.threads);
  Sparse C;
  updated.assemble_sparse_columns(n, C);
  if (C.rows() != N || C.cols() != new_count)
    throw usage_error("sparse back end: assemble_sparse_columns returned the wrong size");
  if (update_method_ == UpdateMethod::Bordered) return add_bordered(std::move(C), start);
  cholmod_common& c = m.common;
  cholmod_factor* L = m.L;
  if (L->is_super || L->is_ll) {  // row-adds modify a simplicial LDL' factor (with room to grow)
    if (!cholmod_l_change_factor(CHOLMOD_REAL, false, false, false, false, L, &c)) {
      summary_.termination = TerminationType::FAILURE;
      summary_.message = std::string("sparse back end: cannot convert the factor for row-adds (") + status_name(c.status) + ")";
      return summary_;
    }
  }
  const double convert_seconds = seconds_since(start);
  // Each row-add appends row k to every column on its elimination path; a column
  // without room moves to the free tail of L->x, and when the tail runs out CHOLMOD
  // reallocates all of L (x grow0). Grow it once up front and generously instead.
  const double saved_grow0 = c.grow0;
  c.grow0 = 2.0;
  {
    const Long* lp = static_cast<const Long*>(L->p);
    const size_t used = static_cast<size_t>(lp[L->n]);
    const size_t want = used + used / 4 + static_cast<size_t>(new_count) * 4096;
    if (L->nzmax < want) cholmod_l_reallocate_factor(want, L, &c);
  }
  struct Grow0Guard {
    cholmod_common& c;
    double saved;
    ~Grow0Guard() { c.grow0 = saved; }
  } grow_guard{c, saved_grow0};
  const auto t_rowadd = std::chrono::steady_clock::now();
  std::vector<Long> ri;
  std::vector<double> rx;
  for (Index col = 0; col < new_count; ++col) {
    const Index k = n + col;
    const Long kp = m.pinv[static_cast<size_t>(k)];
    ri.clear();
    rx.clear();
    bool has_diag = false;
    for (Sparse::InnerIterator it(C, col); it; ++it) {
      if (it.row() > k) continue;  // rows not yet added stay identity until their own row-add
      ri.push_back(m.pinv[static_cast<size_t>(it.row())]);
      rx.push_back(it.value() + (it.row() == k ? m.jitter : 0.0));
      has_diag = has_diag || it.row() == k;
    }
    if (!has_diag) {
      summary_.termination = TerminationType::FAILURE;
      summary_.message = "sparse back end: added observation " + std::to_string(k) + " has no diagonal entry";
      m.free_factor();
      return summary_;
    }
    Long rp[2] = {0, static_cast<Long>(ri.size())};
    cholmod_sparse R{};
    R.nrow = static_cast<size_t>(m.n_total);
    R.ncol = 1;
    R.nzmax = ri.size();
    R.p = rp;
    R.i = ri.data();
    R.x = rx.data();
    R.stype = 0;
    R.itype = CHOLMOD_LONG;
    R.xtype = CHOLMOD_REAL;
    R.dtype = CHOLMOD_DOUBLE;
    R.sorted = false;
    R.packed = true;
    const int ok = cholmod_l_rowadd(static_cast<size_t>(kp), &R, L, &c);
    const double d = static_cast<const double*>(L->x)[static_cast<const Long*>(L->p)[kp]];
    if (!ok || c.status < CHOLMOD_OK || !(d > 0) || !std::isfinite(d)) {
      std::ostringstream msg;
      msg << "sparse back end: the covariance with added observation " << k << " is not positive definite (pivot "
          << d << ", " << status_name(c.status) << "): refit with more jitter or noise";
      m.free_factor();
      summary_.termination = TerminationType::FAILURE;
      summary_.message = msg.str();
      return summary_;
    }
  }
  m.pending.emplace_back(n, std::move(C));
  size_ = N;
  m.factor_size = N;
  std::ostringstream msg;
  msg << "sparse CHOLMOD: added " << new_count << " observations (" << n << " -> " << N
      << ") by cholmod_rowadd on the simplicial LDL' factor (assemble and convert " << convert_seconds
      << " s, row-adds " << seconds_since(t_rowadd) << " s); room for " << update_capacity_left() << " more";
  summary_.termination = TerminationType::SUCCESS;
  summary_.message = msg.str();
  summary_.iterations = static_cast<int>(new_count);
  summary_.seconds = seconds_since(start);
  summary_.peak_memory_bytes = peak_memory_bytes();
  return summary_;
}

// The supernodal tree of forward_sparse (built once per factor, right after the factorisation;
// not thread-safe itself).
void SparseCholmod::Impl::ensure_supernodal_tree() {
  if (!super_of_col.empty()) return;
  const Long* super = static_cast<const Long*>(L->super);
  const Long* pi = static_cast<const Long*>(L->pi);
  const Long* ls = static_cast<const Long*>(L->s);
  const Index ns = static_cast<Index>(L->nsuper);
  super_of_col.resize(static_cast<size_t>(n_total));
  super_parent.assign(static_cast<size_t>(ns), -1);
  for (Index t = 0; t < ns; ++t)
    for (Long c = super[t]; c < super[t + 1]; ++c) super_of_col[static_cast<size_t>(c)] = t;
  super_entries = 0.0;
  for (Index t = 0; t < ns; ++t) {
    const Long ncols = super[t + 1] - super[t];
    super_entries += static_cast<double>(pi[t + 1] - pi[t]) * static_cast<double>(ncols);
    if (pi[t + 1] - pi[t] > ncols) super_parent[static_cast<size_t>(t)] = super_of_col[static_cast<size_t>(ls[pi[t] + ncols])];
  }
}

double SparseCholmod::Impl::reach_share(const Sparse& B1) {
  const Long* super = static_cast<const Long*>(L->super);
  const Long* pi = static_cast<const Long*>(L->pi);
  const Index ns = static_cast<Index>(L->nsuper);
  ensure_supernodal_tree();
  auto entries = [&](Index t) { return static_cast<double>(pi[t + 1] - pi[t]) * static_cast<double>(super[t + 1] - super[t]); };
  std::vector<Index> stamp(static_cast<size_t>(ns), -1);  // the last column whose reach holds t
  double touched = 0.0;
  for (Index j = 0; j < B1.cols(); ++j)
    for (Sparse::InnerIterator it(B1, j); it; ++it)
      for (Index t = super_of_col[static_cast<size_t>(pinv[static_cast<size_t>(it.row())])];
           t >= 0 && stamp[static_cast<size_t>(t)] != j; t = super_parent[static_cast<size_t>(t)]) {
        stamp[static_cast<size_t>(t)] = j;
        touched += entries(t);
      }
  return super_entries > 0.0 ? touched / (super_entries * static_cast<double>(B1.cols())) : 1.0;
}

// W = L^{-1} P B restricted to where it can be nonzero: the columns of the supernodes
// on the paths from B's nonzeros to the root of the supernodal tree (the reach). Each
// supernode on it, children first, does X_J = L_JJ^{-1} X_J and X_R -= L_RJ X_J in dense
// blocks over the right-hand sides that are nonzero there. CHOLMOD's supernodal solve
// takes dense right-hand sides only (all n rows: 1.9 s for 100 columns at n = 1e5),
// and its sparse-set solve one simplicial column at a time.
void SparseCholmod::Impl::forward_sparse(const Sparse& B, std::vector<Index>& rows, MatrixXd& W) {
  const Long* super = static_cast<const Long*>(L->super);
  const Long* pi = static_cast<const Long*>(L->pi);
  const Long* px = static_cast<const Long*>(L->px);
  const Long* ls = static_cast<const Long*>(L->s);
  const double* lx = static_cast<const double*>(L->x);
  const Index ns = static_cast<Index>(L->nsuper), k = B.cols();
  ensure_supernodal_tree();
  std::vector<char> on_path(static_cast<size_t>(ns), 0);
  std::vector<Index> order;
  for (Index j = 0; j < k; ++j)
    for (Sparse::InnerIterator it(B, j); it; ++it)
      for (Index t = super_of_col[static_cast<size_t>(pinv[static_cast<size_t>(it.row())])]; t >= 0 && !on_path[static_cast<size_t>(t)];
           t = super_parent[static_cast<size_t>(t)]) {
        on_path[static_cast<size_t>(t)] = 1;
        order.push_back(t);
      }
  std::sort(order.begin(), order.end());  // a parent's index exceeds its children's
  std::vector<Index> compact(static_cast<size_t>(n_total), -1);
  rows.clear();
  for (Index t : order)
    for (Long c = super[t]; c < super[t + 1]; ++c) {
      compact[static_cast<size_t>(c)] = static_cast<Index>(rows.size());
      rows.push_back(c);
    }
  W = MatrixXd::Zero(static_cast<Index>(rows.size()), k);
  for (Index j = 0; j < k; ++j)
    for (Sparse::InnerIterator it(B, j); it; ++it)
      W(compact[static_cast<size_t>(pinv[static_cast<size_t>(it.row())])], j) += it.value();
  std::vector<Index> active;
  MatrixXd XJ, Y;
  for (Index t : order) {
    const Index first = super[t], c = super[t + 1] - first, nr = pi[t + 1] - pi[t], r = nr - c;
    const Index o = compact[static_cast<size_t>(first)];
    active.clear();
    for (Index j = 0; j < k; ++j)
      if (!W.block(o, j, c, 1).isZero(0)) active.push_back(j);
    if (active.empty()) continue;
    // Eigen's products, not OpenBLAS's: dgemm here gave different bits on 1 and 2 threads
    // (inverse_quadratic_sparse runs chunks on OpenMP threads), and results must not depend on
    // the thread count.
    const Eigen::Map<const MatrixXd> Lt(lx + px[t], nr, c);
    XJ = W(Eigen::seqN(o, c), active);
    Lt.topRows(c).triangularView<Eigen::Lower>().solveInPlace(XJ);
    W(Eigen::seqN(o, c), active) = XJ;
    if (r == 0) continue;
    Y.noalias() = Lt.bottomRows(r) * XJ;
    const Long* R = ls + pi[t] + c;
    for (Index q = 0; q < r; ++q) {
      const Index row = compact[static_cast<size_t>(R[q])];
      if (row < 0) throw numerical_error("sparse back end: forward solve left its reach (internal error)");
      for (size_t a = 0; a < active.size(); ++a) W(row, active[a]) -= Y(q, static_cast<Index>(a));
    }
  }
}

// The k columns C (all N rows) of the observations [n, N) join the border: with
// B1 = C's covered rows, W_new = L^{-1} P B1 (on its reach); against the K observations
// already in the border, X = L_S^{-1} (C_old - W^T W_new); and the new diagonal block
// of the Schur complement's factor is chol(C_new - W_new^T W_new - X^T X).
Summary SparseCholmod::add_bordered(Sparse C, std::chrono::steady_clock::time_point start) {
  Impl& m = *impl_;
  const Index nf = m.factor_size, K = m.border(), n = size_, k = C.cols(), N = n + k;
  const double assemble_seconds = seconds_since(start);
  std::vector<Eigen::Triplet<double>> b1;
  MatrixXd C_old = MatrixXd::Zero(K, k), C_new = MatrixXd::Zero(k, k);
  for (Index col = 0; col < k; ++col)
    for (Sparse::InnerIterator it(C, col); it; ++it) {
      const Index i = it.row();
      if (i < nf) b1.emplace_back(i, col, it.value());
      else if (i < n) C_old(i - nf, col) = it.value();
      else C_new(i - n, col) = it.value();
    }
  C_new.diagonal().array() += m.jitter;  // what the factor's own diagonal carries
  Sparse B1(nf, k);
  B1.setFromTriplets(b1.begin(), b1.end());
  const auto t_solve = std::chrono::steady_clock::now();
  std::vector<Index> new_rows;
  MatrixXd W_new;
  m.forward_sparse(B1, new_rows, W_new);
  // The border's rows become the union of the old and the new reach.
  std::vector<Index> rows;
  std::set_union(m.border_rows.begin(), m.border_rows.end(), new_rows.begin(), new_rows.end(), std::back_inserter(rows));
  MatrixXd W = MatrixXd::Zero(static_cast<Index>(rows.size()), K + k);
  auto place = [&](const std::vector<Index>& from, const MatrixXd& block, Index col0) {
    size_t u = 0;
    for (size_t q = 0; q < from.size(); ++q) {
      while (rows[u] < from[q]) ++u;
      W.block(static_cast<Index>(u), col0, 1, block.cols()) = block.row(static_cast<Index>(q));
    }
  };
  place(m.border_rows, m.border_W, 0);
  place(new_rows, W_new, K);
  // The products read copies of W's column blocks: in the Debug sanitizer build the
  // product of two column blocks of the same matrix came out 0.05 off a plain loop
  // (Release agreed; cause not found), and the copies are small (reach x k).
  const MatrixXd W_old = W.leftCols(K), W_add = W.rightCols(k);
  MatrixXd X = C_old;
  if (K > 0) {
    X.noalias() -= W_old.transpose() * W_add;
    m.border_L.triangularView<Eigen::Lower>().solveInPlace(X);
  }
  MatrixXd S = C_new;
  S.noalias() -= W_add.transpose() * W_add;
  S.noalias() -= X.transpose() * X;
  const Eigen::LLT<MatrixXd> schur(S);
  Summary out = summary_;
  out.seconds = seconds_since(start);
  if (schur.info() != Eigen::Success) {
    out.termination = TerminationType::FAILURE;
    out.message = "sparse back end: the covariance with the " + std::to_string(k) +
                  " added observations is not positive definite (their Schur complement has no Cholesky factor; "
                  "duplicate points or too little noise?): nothing added, the factorisation of " +
                  std::to_string(n) + " observations is kept";
    return out;
  }
  m.border_rows = std::move(rows);
  m.border_W = std::move(W);
  MatrixXd Ls = MatrixXd::Zero(K + k, K + k);
  Ls.topLeftCorner(K, K) = m.border_L;
  Ls.bottomLeftCorner(k, K) = X.transpose();
  Ls.bottomRightCorner(k, k) = schur.matrixL();
  m.border_L = std::move(Ls);
  m.pending.emplace_back(n, std::move(C));
  size_ = N;
  std::ostringstream msg;
  msg << "sparse CHOLMOD: added " << k << " observations (" << n << " -> " << N
      << ") by a bordered update of the supernodal factor of " << nf << " (assemble " << assemble_seconds
      << " s, forward solve on " << new_rows.size() << " of " << m.n_total << " rows and Schur complement "
      << seconds_since(t_solve) << " s); border " << K + k << ", room for " << update_capacity_left() << " more";
  summary_.termination = TerminationType::SUCCESS;
  summary_.message = msg.str();
  summary_.iterations = static_cast<int>(k);
  summary_.seconds = seconds_since(start);
  summary_.peak_memory_bytes = peak_memory_bytes();
  return summary_;
}

}  // namespace gpis::solvers
