#include "gpis/solvers/inducing_selection.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "gpis/error.h"

namespace gpis::solvers {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

VectorXd kernel_diagonal(const CovarianceSource& A) {
  const Index n = A.size();
  VectorXd d(n);
  for (Index i = 0; i < n; ++i) d[i] = A.block({i}, {i})(0, 0);
  return d;
}

PivotedCholesky pivoted_cholesky(const VectorXd& diagonal, const std::function<VectorXd(Index)>& column, int k,
                                 double relative_floor, bool keep_columns) {
  const Index n = diagonal.size();
  const Index rank_max = std::min<Index>(k, n);
  PivotedCholesky out;
  out.L.resize(n, rank_max);
  VectorXd d = diagonal.cwiseMax(0.0);
  const double floor = relative_floor * (n > 0 ? d.maxCoeff() : 0.0);
  std::vector<char> chosen(static_cast<size_t>(n), 0);
  Index rank = 0;
  for (; rank < rank_max; ++rank) {
    Index p = -1;
    double best = -1;
    for (Index i = 0; i < n; ++i)
      if (!chosen[static_cast<size_t>(i)] && d[i] > best) best = d[i], p = i;
    if (p < 0 || best <= floor) break;
    VectorXd col = column(p);
    if (keep_columns) out.columns.push_back(col);
    if (rank > 0) col.noalias() -= out.L.leftCols(rank) * out.L.row(p).head(rank).transpose();
    out.L.col(rank) = col / std::sqrt(best);
    d -= out.L.col(rank).cwiseAbs2();
    d = d.cwiseMax(0.0);
    d[p] = 0;
    chosen[static_cast<size_t>(p)] = 1;
    out.pivots.push_back(p);
  }
  out.L.conservativeResize(n, rank);
  out.residual_diagonal = d;
  return out;
}

InducingSet select_inducing(const CovarianceSource& A, int m, const std::string& rule, std::uint64_t seed) {
  const Index n = A.size();
  if (m <= 0 || m > n)
    throw usage_error("--inducing: m = " + std::to_string(m) + " must lie in [1, n = " + std::to_string(n) + "]");
  InducingSet set;
  std::vector<Index> all(static_cast<size_t>(n));
  std::iota(all.begin(), all.end(), Index{0});
  auto column = [&](Index j) -> VectorXd { return A.block(all, {j}); };

  if (rule == "random") {
    // Partial Fisher-Yates with an explicit uniform draw (deterministic for a seed).
    std::mt19937_64 rng(seed);
    for (Index i = 0; i < m; ++i) {
      const Index j = i + static_cast<Index>(rng() % static_cast<std::uint64_t>(n - i));
      std::swap(all[static_cast<size_t>(i)], all[static_cast<size_t>(j)]);
    }
    set.indices.assign(all.begin(), all.begin() + m);
    std::iota(all.begin(), all.end(), Index{0});  // column() reads every row
    return set;
  }
  if (rule == "farthest") {
    const VectorXd diag = kernel_diagonal(A);
    std::mt19937_64 rng(seed);
    Index next = static_cast<Index>(rng() % static_cast<std::uint64_t>(n));
    VectorXd nearest = VectorXd::Constant(n, INFINITY);  // squared feature-space distance to the set
    set.columns.resize(n, m);
    for (Index a = 0; a < m; ++a) {
      set.indices.push_back(next);
      set.columns.col(a) = column(next);
      const VectorXd dist = (diag.array() + diag[next] - 2 * set.columns.col(a).array()).max(0.0);
      nearest = nearest.cwiseMin(dist);
      nearest[next] = -1;  // chosen (the running minimum keeps it at -1)
      nearest.maxCoeff(&next);
    }
    return set;
  }
  if (rule == "greedy") {
    PivotedCholesky pc = pivoted_cholesky(kernel_diagonal(A), column, m, 0.0, true);
    set.indices = pc.pivots;
    set.columns.resize(n, m);
    for (size_t a = 0; a < pc.columns.size(); ++a) set.columns.col(static_cast<Index>(a)) = pc.columns[a];
    // Rank exhausted (duplicates): fill up with the not-yet-chosen points in index order.
    std::vector<char> chosen(static_cast<size_t>(n), 0);
    for (Index c : set.indices) chosen[static_cast<size_t>(c)] = 1;
    for (Index i = 0; i < n && static_cast<Index>(set.indices.size()) < m; ++i)
      if (!chosen[static_cast<size_t>(i)]) {
        set.columns.col(static_cast<Index>(set.indices.size())) = column(i);
        set.indices.push_back(i);
      }
    return set;
  }
  throw usage_error("--selection: unknown rule '" + rule + "' (expected random, farthest or greedy)");
}

}  // namespace gpis::solvers
