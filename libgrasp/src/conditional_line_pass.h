#pragma once
// Internal to gpis_grasp: the conditional Monte Carlo pass along a line
// (ContactMethod::Conditional, contact_distribution.h), shared by the contact
// distribution and the first-contact normals (first_contact_normals.h).
//
// The factor f = m + L z of monte_carlo.h (rows in joint order: the first T rows
// are f at the line points, further rows the gradients) is rotated, z = Q (s, w)
// with Q orthogonal, so that
//  * s lies along L_f^T 1, the direction that moves every f_k together, and
//  * the other f columns are orthogonal and in decreasing norm (an SVD of the f
//    block on the complement of s): the leading lattice coordinates carry the most
//    variance of f; the coordinates that (to 1e-8 relative) move only the gradients
//    come last, themselves in decreasing norm of the gradient rows.
// Any rotation of w is exact (w is isotropic); the order only helps the lattice.
// Given w every row is a(w) + b s, so {f_0..f_k > 0} is an interval (lo_k, hi_k) of
// s: P(f_0..f_k > 0 | w) = Phi(hi_k) - Phi(lo_k) for every k in one sweep, and
// {first = k} given w is the piece of s the k-th constraint cut off.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/monte_carlo.h"
#include "gpis/grasp/mvn_cdf.h"
#include "gpis/solvers/dense_svd.h"

namespace gpis::grasp::detail {

// The conditional passes' adaptive budget: run(first, last) adds lattice points first..last of
// every shift; rounds of first_target points, then doubling the total, until met(done) or the
// next round would pass max_points. Returns the points per shift done.
template <class Run, class Met>
std::int64_t doubling_rounds(std::int64_t first_target, std::int64_t max_points, Run&& run, Met&& met) {
  std::int64_t done = 0, target = first_target;
  while (true) {
    run(done + 1, target);
    done = target;
    if (met(done) || 2 * done > max_points) return done;
    target = 2 * done;
  }
}

// Per-shift estimates of P(first = k) (T x M) and P(miss) (1 x M) into the summary:
// means, standard errors over the shifts, prefixes by telescoping (contact_distribution.cpp).
void summarise_shifts(const Eigen::MatrixXd& first_s, const Eigen::RowVectorXd& miss, ContactDistribution& out);

struct RotatedLineFactor {
  Eigen::Index T = 0;     // f rows (the first T)
  Eigen::VectorXd mean;   // n
  Eigen::VectorXd b;      // n: coefficient of s
  Eigen::MatrixXd A;      // n x (rank - 1): coefficients of w
  Eigen::Index f_columns = 0;  // the leading columns of A that move f; the rest (to 1e-8) move only gradients
  int lattice_dim() const { return static_cast<int>(A.cols()); }
};

inline RotatedLineFactor rotate_line_factor(const JointFactor& F, Eigen::Index T) {
  const Eigen::Index n = F.L.rows(), r = F.L.cols();
  RotatedLineFactor out;
  out.T = T;
  out.mean = F.mean;
  if (r == 0) {
    out.b = Eigen::VectorXd::Zero(n);
    out.A.resize(n, 0);
    return out;
  }
  Eigen::VectorXd v = F.L.topRows(T).transpose() * Eigen::VectorXd::Ones(T);
  Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(r, r);
  if (v.norm() > 0.0) {
    v.normalize();
    Q = Eigen::HouseholderQR<Eigen::MatrixXd>(v).householderQ();
  }
  const Eigen::MatrixXd LQ = F.L * Q;
  out.b = LQ.col(0);
  out.A = LQ.rightCols(r - 1);
  if (r > 1) {
    const solvers::RightSingularBasis svd = solvers::right_singular_basis(out.A.topRows(T));
    out.A = out.A * svd.V;
    // The columns that (numerically) do not move f: ordered by the gradient rows the same way.
    const Eigen::VectorXd& sv = svd.singular_values;
    Eigen::Index rank_f = 0;
    // Relative to the f rows' whole scale (s's column too): round-off in a column orthogonal to s
    // must not count as moving f.
    const double f_scale = std::max(sv.size() > 0 ? sv(0) : 0.0, out.b.head(T).norm());
    while (rank_f < sv.size() && sv(rank_f) > 1e-8 * f_scale) ++rank_f;
    out.f_columns = rank_f;
    const Eigen::Index rest = out.A.cols() - rank_f;
    if (n > T && rest > 1) {
      out.A.rightCols(rest) = out.A.rightCols(rest) * solvers::right_singular_basis(out.A.bottomRows(n - T).rightCols(rest)).V;
    }
    // Canonical signs (the SVD's are arbitrary, and one coordinate's sign changes the lattice
    // point set): sum_j (j + 1)^2 A(j, c) > 0 over the f rows (all rows for the gradient-only
    // columns). Not the largest entry: a line symmetric about its middle has antisymmetric
    // columns whose extremes tie; not a linear ramp: every column's f rows sum to 0 (they are
    // orthogonal to s), so a symmetric column is orthogonal to it. The rotated factor is then a continuous
    // function of the covariance, so nearly equal inputs (two back ends) give nearly equal
    // estimates.
    for (Eigen::Index c = 0; c < out.A.cols(); ++c) {
      const Eigen::Index rows = c < rank_f ? T : n;
      const Eigen::VectorXd ramp = Eigen::VectorXd::LinSpaced(rows, 1.0, static_cast<double>(rows)).array().square();
      if (ramp.dot(out.A.col(c).head(rows)) < 0.0) out.A.col(c) *= -1.0;
    }
  }
  return out;
}

// Per-shift sums for the control variates of the contact distribution (contact_distribution.cpp):
// for the f rows k with control[k], d_k(w) = P(f_{k-1} > 0, f_k <= 0 | w) (k = 0: P(f_0 <= 0 | w)),
// whose expectation is a bivariate normal probability. h_k(w) = P(first = k | w) <= d_k(w), and
// on a line that crosses the surface once the two are equal. Each sum runs over the evaluations
// (a lattice point and its antithetic, each with weight 1/2, as first_sum).
struct ControlSums {
  const std::vector<char>* control = nullptr;  // T flags
  Eigen::Index rows = 0;                       // 1 + the last control row (rows past it are skipped as before)
  double* d = nullptr;                         // T: sum d_k
  double* dd = nullptr;                        // T: sum d_k^2
  double* hd = nullptr;                        // T: sum h_k d_k
  double* hh = nullptr;                        // T: sum h_k^2 (every row, control or not)
  double* miss2 = nullptr;                     // sum P(miss | w)^2
};

class ConditionalLinePass {
 public:
  static constexpr Eigen::Index kChunk = 256;  // lattice points per block of the pass

  ConditionalLinePass(const RotatedLineFactor& factor, int shifts, std::uint64_t seed)
      : f_(factor), lattice_(std::max(factor.lattice_dim(), 1)),
        shift_(std::max(factor.lattice_dim(), 1), shifts), tail_(NormalTailTable::instance()) {
    neg_inv_b_ = Eigen::VectorXd::Zero(factor.T);
    for (Eigen::Index j = 0; j < factor.T; ++j)
      if (factor.b(j) != 0.0) neg_inv_b_(j) = -1.0 / factor.b(j);
    // Shift s's coordinate i from its own stream: the leading coordinates do not change with
    // the factor's rank (two back ends whose ranks differ by a negligible column agree).
    for (int s = 0; s < shifts; ++s)
      for (Eigen::Index i = 0; i < shift_.rows(); ++i)
        shift_(i, s) = uniform_from_bits(block_seed(block_seed(seed, static_cast<std::uint64_t>(s)),
                                                    static_cast<std::uint64_t>(i)));
  }

  // P(Z > x), and Phi(hi) - Phi(lo) for lo <= hi (absolute error <= 1e-11, mvn_cdf.h).
  double upper(double x) const { return tail_.upper(x); }
  double interval(double lo, double hi) const { return hi > lo ? upper(lo) - upper(hi) : 0.0; }

  // Row `row` of the factor at lattice normals w: mean + A.row(row) w (its s coefficient is b(row)).
  double row_value(Eigen::Index row, const double* w) const {
    const int dw = f_.lattice_dim();
    return f_.mean(row) + (dw > 0 ? f_.A.row(row).dot(Eigen::Map<const Eigen::VectorXd>(w, dw)) : 0.0);
  }

  // Lattice points first..last (inclusive) of shift s. Every point w is used with its
  // antithetic -w (the pair shares the quantiles and the product A w), each with weight
  // 1/2. Adds P(first = k | w) to first_sum[k] and P(miss | w) to miss_sum; for every k
  // with P(first = k | w) > 0 calls on_contact(e, w, k, s_lo, s_hi, mass): e the evaluation
  // within its chunk of kChunk points (0..B-1 the points first + e, B..2B-1 their
  // antithetics), w its lattice_dim() normals, (s_lo, s_hi) the interval of s where
  // first = k, mass its weighted probability. The f rows are formed in blocks of kRows
  // for the points still undecided, so rows past every point's contact are skipped.
  template <class OnContact>
  void run(int s, std::int64_t first, std::int64_t last, double* first_sum, double& miss_sum,
           OnContact&& on_contact, const ControlSums* controls = nullptr) const {
    constexpr Eigen::Index kRows = 16;
    const int dw = f_.lattice_dim();
    const Eigen::Index T = f_.T;
    // Columns 0..B-1: the lattice points; B..2B-1: their antithetics.
    Eigen::MatrixXd W(std::max(dw, 1), 2 * kChunk), AWt(kChunk, kRows);
    Eigen::ArrayXd t(2 * kChunk);
    std::vector<int> cut(2 * kChunk);
    W.setZero();
    std::vector<double> u(static_cast<std::size_t>(std::max(dw, 1)));
    // Per evaluation: the interval (lo, hi) of s with f > 0 so far, Q(lo), Q(hi), its mass.
    Eigen::ArrayXd lo(2 * kChunk), hi(2 * kChunk), upper_lo(2 * kChunk), upper_hi(2 * kChunk), prev(2 * kChunk);
    // Controls: the s-interval (pos_lo, pos_hi) where the previous row is > 0, its Q values, and d.
    Eigen::ArrayXd pos_lo(2 * kChunk), pos_hi(2 * kChunk), q_pos_lo(2 * kChunk), q_pos_hi(2 * kChunk), dv(2 * kChunk),
        qt(2 * kChunk);
    const Eigen::Index control_rows = controls ? controls->rows : 0;
    for (std::int64_t start = first; start <= last; start += kChunk) {
      const Eigen::Index B = static_cast<Eigen::Index>(std::min<std::int64_t>(kChunk, last - start + 1));
      for (Eigen::Index c = 0; c < B; ++c) {
        lattice_.point(start + c, shift_.col(s), u.data());
        for (int i = 0; i < dw; ++i) {
          W(i, c) = normal_quantile_approx(std::min(std::max(u[static_cast<std::size_t>(i)], 1e-16), 1.0 - 1e-16));
          W(i, B + c) = -W(i, c);
        }
      }
      const Eigen::Index E = 2 * B;
      // s is confined to [-8.5, 8.5] (NormalTailTable's range; the mass outside is < 2e-17), so
      // thresholds beyond it cut nothing and cost nothing.
      lo.head(E).setConstant(-8.5);
      hi.head(E).setConstant(8.5);
      upper_lo.head(E).setOnes();
      upper_hi.head(E).setZero();
      prev.head(E).setConstant(0.5);
      Eigen::Index active = E;
      pos_lo.head(E).setConstant(-kSRange);
      pos_hi.head(E).setConstant(kSRange);
      q_pos_lo.head(E).setOnes();
      q_pos_hi.head(E).setZero();
      for (Eigen::Index r0 = 0; r0 < T && (active > 0 || r0 < control_rows); r0 += kRows) {
        const Eigen::Index rb = std::min(kRows, T - r0);
        // Row-major over the evaluations: AWt(c, i) = (A w_c) at row r0 + i.
        if (dw > 0)
          AWt.topLeftCorner(B, rb).noalias() = W.topLeftCorner(dw, B).transpose() * f_.A.middleRows(r0, rb).transpose();
        else
          AWt.topLeftCorner(B, rb).setZero();
        for (Eigen::Index i = 0; i < rb; ++i) {
          const Eigen::Index j = r0 + i;
          const double m = f_.mean(j), bj = f_.b(j), scale = bj != 0.0 ? neg_inv_b_(j) : 1.0;
          const double* aw = AWt.col(i).data();
          // t: the threshold of s for f_j > 0 (b_j != 0), or f_j itself (b_j = 0).
          for (Eigen::Index c = 0; c < B; ++c) t(c) = (m + aw[c]) * scale;
          for (Eigen::Index c = 0; c < B; ++c) t(B + c) = (m - aw[c]) * scale;
          // The evaluations whose interval this row cuts (branch-free compaction).
          int n = 0;
          if (bj > 0.0) {
            for (Eigen::Index e = 0; e < E; ++e) {
              cut[static_cast<std::size_t>(n)] = static_cast<int>(e);
              n += (t(e) > lo(e)) & (prev(e) > 0.0);
            }
          } else if (bj < 0.0) {
            for (Eigen::Index e = 0; e < E; ++e) {
              cut[static_cast<std::size_t>(n)] = static_cast<int>(e);
              n += (t(e) < hi(e)) & (prev(e) > 0.0);
            }
          } else {
            for (Eigen::Index e = 0; e < E; ++e) {
              cut[static_cast<std::size_t>(n)] = static_cast<int>(e);
              n += !(t(e) > 0.0) & (prev(e) > 0.0);
            }
          }
          const bool control = j < control_rows && (*controls->control)[static_cast<std::size_t>(j)];
          const bool before_control = j + 1 < control_rows && (*controls->control)[static_cast<std::size_t>(j + 1)];
          const bool tabulated = (control || before_control) && bj != 0.0;  // qt(e) = Q(t(e)) for every e
          if (tabulated)
            for (Eigen::Index e = 0; e < E; ++e) qt(e) = upper(t(e));
          if (control) control_row(j, bj, E, t, qt, pos_lo, pos_hi, q_pos_lo, q_pos_hi, dv, *controls);
          else if (before_control) positive_set(bj, E, t, qt, pos_lo, pos_hi, q_pos_lo, q_pos_hi);
          double added = 0.0, hd = 0.0, hh = 0.0;
          for (int q = 0; q < n; ++q) {
            const Eigen::Index e = cut[static_cast<std::size_t>(q)];
            double cut_lo, cut_hi;  // the piece of (lo, hi) where f_j <= 0
            if (bj > 0.0) {
              cut_lo = lo(e);
              cut_hi = std::min(t(e), hi(e));
              lo(e) = t(e);
              upper_lo(e) = tabulated ? qt(e) : upper(t(e));
            } else if (bj < 0.0) {
              cut_lo = std::max(t(e), lo(e));
              cut_hi = hi(e);
              hi(e) = t(e);
              upper_hi(e) = tabulated ? qt(e) : upper(t(e));
            } else {
              cut_lo = lo(e);
              cut_hi = hi(e);
              hi(e) = -INFINITY;
            }
            const double p = prev(e);
            const double mass = hi(e) <= lo(e) ? 0.0 : std::min(p, std::max(0.0, 0.5 * (upper_lo(e) - upper_hi(e))));
            const double contact = p - mass;
            added += contact;
            if (contact > 0.0) on_contact(e, W.col(e).data(), j, cut_lo, cut_hi, contact);
            if (control) hd += contact * dv(e);
            hh += contact * contact;
            prev(e) = mass;
          }
          first_sum[j] += added;
          if (control) controls->hd[j] += hd;
          if (controls) controls->hh[j] += hh;
        }
        active = (prev.head(E) > 0.0).count();
      }
      for (Eigen::Index e = 0; e < E; ++e) miss_sum += prev(e);
      if (controls) *controls->miss2 += prev.head(E).square().sum();
    }
  }

 private:
  static constexpr double kSRange = 9.0;  // beyond NormalTailTable's range: Q = 1 and 0 there

  // The s-interval where row j is > 0 (t: its thresholds, or its values where b_j = 0), into pos.
  void positive_set(double bj, Eigen::Index E, const Eigen::ArrayXd& t, const Eigen::ArrayXd& qt,
                    Eigen::ArrayXd& pos_lo, Eigen::ArrayXd& pos_hi, Eigen::ArrayXd& q_pos_lo,
                    Eigen::ArrayXd& q_pos_hi) const {
    for (Eigen::Index e = 0; e < E; ++e) {
      if (bj > 0.0) {  // s > t
        pos_lo(e) = t(e);
        q_pos_lo(e) = qt(e);
        pos_hi(e) = kSRange;
        q_pos_hi(e) = 0.0;
      } else if (bj < 0.0) {  // s < t
        pos_lo(e) = -kSRange;
        q_pos_lo(e) = 1.0;
        pos_hi(e) = t(e);
        q_pos_hi(e) = qt(e);
      } else {  // all s or none
        const bool positive = t(e) > 0.0;
        pos_lo(e) = positive ? -kSRange : kSRange;
        q_pos_lo(e) = positive ? 1.0 : 0.0;
        pos_hi(e) = kSRange;
        q_pos_hi(e) = 0.0;
      }
    }
  }

  // d_j = (1/2) P(f_{j-1} > 0, f_j <= 0 | w) for every evaluation (the previous row's positive set
  // in pos), its sums into the controls, then row j's positive set into pos.
  void control_row(Eigen::Index j, double bj, Eigen::Index E, const Eigen::ArrayXd& t, const Eigen::ArrayXd& qt,
                   Eigen::ArrayXd& pos_lo,
                   Eigen::ArrayXd& pos_hi, Eigen::ArrayXd& q_pos_lo, Eigen::ArrayXd& q_pos_hi, Eigen::ArrayXd& dv,
                   const ControlSums& c) const {
    for (Eigen::Index e = 0; e < E; ++e) {
      // Row j's non-positive set (lo, hi) with its Q values.
      double lo = -kSRange, hi = kSRange, q_lo = 1.0, q_hi = 0.0;
      if (bj > 0.0) {  // s <= t
        hi = t(e);
        q_hi = qt(e);
      } else if (bj < 0.0) {  // s >= t
        lo = t(e);
        q_lo = qt(e);
      } else if (t(e) > 0.0) {
        hi = lo;
      }
      if (pos_lo(e) > lo) {
        lo = pos_lo(e);
        q_lo = q_pos_lo(e);
      }
      if (pos_hi(e) < hi) {
        hi = pos_hi(e);
        q_hi = q_pos_hi(e);
      }
      dv(e) = hi > lo ? 0.5 * std::max(0.0, q_lo - q_hi) : 0.0;
    }
    c.d[j] += dv.head(E).sum();
    c.dd[j] += dv.head(E).square().sum();
    positive_set(bj, E, t, qt, pos_lo, pos_hi, q_pos_lo, q_pos_hi);
  }

  const RotatedLineFactor& f_;
  RichtmyerLattice lattice_;
  Eigen::MatrixXd shift_;
  const NormalTailTable& tail_;
  Eigen::VectorXd neg_inv_b_;  // -1 / b_j on the f rows (0 where b_j = 0)
};

}  // namespace gpis::grasp::detail
