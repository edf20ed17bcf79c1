#include "gpis/gp/compact_gram.h"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "gpis/error.h"

namespace gpis::gp {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Sparse = Eigen::SparseMatrix<double>;

namespace {

// nanoflann's view of the columns of a dim x n matrix.
struct PointCloud {
  const Points& X;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(X.cols()); }
  double kdtree_get_pt(size_t i, size_t k) const { return X(static_cast<Index>(k), static_cast<Index>(i)); }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>, PointCloud, -1, size_t>;

}  // namespace

struct PointIndex::Tree {
  explicit Tree(const Points& X) : cloud{X}, kd(static_cast<size_t>(X.rows()), cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
  PointCloud cloud;
  KdTree kd;
};

namespace {

double checked_radius(const Kernel& kernel, const Points& X) {
  const double r = kernel.support_radius();
  if (!std::isfinite(r))
    throw usage_error("kernel " + kernel.name() + " has no compact support: the sparse back end needs wendland2 or wendland4");
  if (X.rows() != kernel.dim())
    throw usage_error("kernel is " + std::to_string(kernel.dim()) + "-D but the points have " +
                      std::to_string(X.rows()) + " coordinates");
  if (X.cols() > std::numeric_limits<int>::max()) throw usage_error("too many points for the sparse assembly");
  return r;
}

struct Entry {
  int row;
  double value;
};

// For each query column j = first.. of Q (in parallel over the queries), the rows of the indexed
// points within the support, sorted: within(c, j, rows) with c = j - first.
template <class Within>
void for_each_query_neighbours(const Kernel& kernel, const PointIndex& index, const Points& Q, Index first, Within within) {
  const Points& X = index.points();
  const double radius = checked_radius(kernel, X);
  if (Q.rows() != X.rows()) throw usage_error("compact Gram: the queries and the points differ in dimension");
  const KdTree& tree = index.tree().kd;
  const Index cols = Q.cols() - first;
  const double r2 = radius * radius;
  const nanoflann::SearchParams params(32, 0.0f, false);
#pragma omp parallel
  {
    std::vector<std::pair<size_t, double>> found;
    std::vector<Index> rows;
#pragma omp for schedule(dynamic, 64)
    for (Index c = 0; c < cols; ++c) {
      const Index j = first + c;
      found.clear();
      tree.radiusSearch(Q.col(j).data(), r2, found, params);
      rows.clear();
      for (const auto& hit : found) rows.push_back(static_cast<Index>(hit.first));
      std::sort(rows.begin(), rows.end());
      within(c, j, rows);
    }
  }
}

// For each query column j = first.. of Q, the points of X within the support with the
// row filter keep(row, j), as sorted (row, k) entries. When noise is given (Q is X),
// the diagonal gets noise[row] where row == j.
template <class Keep>
std::vector<std::vector<Entry>> neighbour_columns(const Kernel& kernel, const PointIndex& index, const Points& Q,
                                                  Index first, const VectorXd* noise, Keep keep) {
  const Points& X = index.points();
  std::vector<std::vector<Entry>> columns(static_cast<size_t>(Q.cols() - first));
  for_each_query_neighbours(kernel, index, Q, first, [&](Index c, Index j, const std::vector<Index>& rows) {
    auto& column = columns[static_cast<size_t>(c)];
    column.reserve(rows.size());
    for (const Index row : rows) {
      if (!keep(row, j)) continue;
      double v = kernel.value(X.col(row).data(), Q.col(j).data());
      if (noise && row == j) v += (*noise)[row];
      else if (v == 0.0) continue;
      column.push_back({static_cast<int>(row), v});
    }
  });
  return columns;
}

Sparse to_sparse(Index rows, const std::vector<std::vector<Entry>>& columns) {
  Sparse A(rows, static_cast<Index>(columns.size()));
  size_t nnz = 0;
  for (const auto& c : columns) nnz += c.size();
  if (nnz > static_cast<size_t>(std::numeric_limits<int>::max()))
    throw usage_error("sparse covariance has " + std::to_string(nnz) +
                      " stored entries, more than 32-bit indices allow: reduce the support radius");
  A.resizeNonZeros(static_cast<Index>(nnz));
  int* outer = A.outerIndexPtr();
  int* inner = A.innerIndexPtr();
  double* values = A.valuePtr();
  int at = 0;
  for (size_t c = 0; c < columns.size(); ++c) {
    outer[c] = at;
    for (const Entry& e : columns[c]) {
      inner[at] = e.row;
      values[at] = e.value;
      ++at;
    }
  }
  outer[columns.size()] = at;
  return A;
}

void check_noise(const Points& X, const VectorXd& noise) {
  if (noise.size() != X.cols()) throw usage_error("compact Gram: noise has the wrong length");
}

}  // namespace

PointIndex::PointIndex(Points X) : X_(std::move(X)) {
  if (X_.cols() > std::numeric_limits<int>::max()) throw usage_error("too many points for the sparse assembly");
  tree_ = std::make_unique<Tree>(X_);
}

PointIndex::~PointIndex() = default;

Sparse compact_gram_lower(const Kernel& kernel, const Points& X, const VectorXd& noise) {
  check_noise(X, noise);
  const auto columns = neighbour_columns(kernel, PointIndex(X), X, 0, &noise, [](Index row, Index j) { return row >= j; });
  return to_sparse(X.cols(), columns);
}

Sparse compact_gram_columns(const Kernel& kernel, const Points& X, const VectorXd& noise, Index first) {
  check_noise(X, noise);
  if (first < 0 || first > X.cols()) throw usage_error("compact Gram: first column out of range");
  const auto columns = neighbour_columns(kernel, PointIndex(X), X, first, &noise, [](Index, Index) { return true; });
  return to_sparse(X.cols(), columns);
}

Sparse compact_cross_gram(const Kernel& kernel, const Points& X, const Points& Q) {
  return compact_cross_gram(kernel, PointIndex(X), Q);
}

Sparse compact_cross_gram(const Kernel& kernel, const PointIndex& X, const Points& Q) {
  const auto columns = neighbour_columns(kernel, X, Q, 0, nullptr, [](Index, Index) { return true; });
  return to_sparse(X.points().cols(), columns);
}

Sparse compact_cross_gram_joint(const Kernel& kernel, const Points& X, const Points& Q) {
  return compact_cross_gram_joint(kernel, PointIndex(X), Q);
}

Sparse compact_cross_gram_joint(const Kernel& kernel, const PointIndex& index, const Points& Q) {
  const Points& X = index.points();
  // Per pair within the support, the kernel's block: row 0 is (k, dk/dq_1, ..., dk/dq_d).
  const Index q = Q.cols();
  const int dim = kernel.dim();
  std::vector<std::vector<Entry>> columns(static_cast<size_t>(q * (dim + 1)));
  for_each_query_neighbours(kernel, index, Q, 0, [&](Index, Index t, const std::vector<Index>& rows) {
    MatrixXd B(dim + 1, dim + 1);
    for (const Index row : rows) {
      kernel.block(X.col(row).data(), Q.col(t).data(), B);
      for (int b = 0; b <= dim; ++b) {
        if (B(0, b) == 0.0) continue;
        const Index col = b == 0 ? t : q + t * dim + (b - 1);
        columns[static_cast<size_t>(col)].push_back({static_cast<int>(row), B(0, b)});
      }
    }
  });
  return to_sparse(X.cols(), columns);
}

Sparse compact_joint_prior_lower(const Kernel& kernel, const PointIndex& index, const VectorXd& noise, const Points& Q,
                                 Index gradients_from) {
  const Points& X = index.points();
  check_noise(X, noise);
  const Index n = X.cols(), q = Q.cols();
  const int dim = kernel.dim();
  if (gradients_from < 0 || gradients_from > q) throw usage_error("compact joint prior: gradients_from out of range");
  const Index m = q + (q - gradients_from) * dim;
  // Q's entry of point t and component b (0: f, 1 + i: d_i f), or -1 where it has no gradient.
  const auto entry = [&](Index t, int b) -> Index {
    if (b == 0) return t;
    return t < gradients_from ? -1 : q + (t - gradients_from) * dim + (b - 1);
  };
  // The observations' columns: K(X, X) + noise (rows >= j), then their rows of K(Q, x_j).
  const Sparse A = compact_gram_lower(kernel, X, noise);
  const Sparse KQX = compact_cross_gram_joint(kernel, index, Q).transpose();  // (q + q dim) x n, every gradient
  // Its row of point t's component b (t values first, then gradients by point) to Q's entry:
  // monotone, so each column's entries stay sorted.
  const auto entry_of_row = [&](Index r) { return r < q ? r : entry((r - q) / dim, static_cast<int>((r - q) % dim) + 1); };
  // Q's own block by the pairs of queries within the support.
  std::vector<std::vector<Entry>> q_columns(static_cast<size_t>(m));
  const PointIndex q_index(Q);
  for_each_query_neighbours(kernel, q_index, Q, 0, [&](Index, Index t, const std::vector<Index>& near) {
    MatrixXd B(dim + 1, dim + 1);
    for (const Index s : near) {
      kernel.block(Q.col(s).data(), Q.col(t).data(), B);  // B(a, b) = cov(component a at s, b at t)
      for (int b = 0; b <= dim; ++b) {
        const Index col = entry(t, b);
        if (col < 0) continue;
        for (int a = 0; a <= dim; ++a) {
          const Index row = entry(s, a);
          if (row < col || (row != col && B(a, b) == 0.0)) continue;
          q_columns[static_cast<size_t>(col)].push_back({static_cast<int>(n + row), B(a, b)});
        }
      }
    }
  });
  std::vector<std::vector<Entry>> columns(static_cast<size_t>(n + m));
  for (Index j = 0; j < n; ++j) {
    auto& column = columns[static_cast<size_t>(j)];
    for (Sparse::InnerIterator it(A, j); it; ++it) column.push_back({static_cast<int>(it.row()), it.value()});
    for (Sparse::InnerIterator it(KQX, j); it; ++it) {
      const Index e = entry_of_row(it.row());
      if (e >= 0) column.push_back({static_cast<int>(n + e), it.value()});
    }
  }
  for (Index c = 0; c < m; ++c) {
    auto& column = q_columns[static_cast<size_t>(c)];
    std::sort(column.begin(), column.end(), [](const Entry& a, const Entry& b) { return a.row < b.row; });
    columns[static_cast<size_t>(n + c)] = std::move(column);
  }
  return to_sparse(n + m, columns);
}

VectorXd compact_contract_param_gradient(const Kernel& kernel, const Points& X, const Sparse& W) {
  if (W.rows() != X.cols() || W.cols() != X.cols())
    throw usage_error("compact_contract_param_gradient: W has the wrong size");
  if (X.rows() != kernel.dim()) throw usage_error("compact_contract_param_gradient: points have the wrong dimension");
  const int P = kernel.num_params();
  const Index n = X.cols();
  MatrixXd partial = MatrixXd::Zero(P, n);  // per-column sums, added in order: deterministic
#pragma omp parallel
  {
    VectorXd dk(P);
#pragma omp for schedule(dynamic, 256)
    for (Index j = 0; j < n; ++j) {
      for (Sparse::InnerIterator it(W, j); it; ++it) {
        const Index i = it.row();
        if (i < j) continue;  // the lower triangle stands for the symmetric W
        kernel.value_param_gradient(X.col(i).data(), X.col(j).data(), dk.data());
        partial.col(j) += (i == j ? 1.0 : 2.0) * it.value() * dk;
      }
    }
  }
  VectorXd out = VectorXd::Zero(P);
  for (Index j = 0; j < n; ++j) out += partial.col(j);
  return out;
}

}  // namespace gpis::gp
