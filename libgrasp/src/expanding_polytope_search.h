#pragma once
// The expanding-polytope search of expanding_polytope.h as a class template on the wrench
// dimension D (internal to libgrasp). Each D is instantiated in a file of its own
// (expanding_polytope_<D>.cpp): one translation unit with all four took 98 s at -O3, against
// about 15 s for each alone (docs/benchmarks.md, issue 19), and the build runs them side by side.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <tuple>
#include <vector>

#include <Eigen/Dense>

#include "gpis/grasp/expanding_polytope.h"

namespace gpis::grasp::expanding_polytope_detail {


// Relative tolerances (of the largest point norm): a support point within kBeyond of a facet
// plane is not beyond it; a facet whose edges' QR has a diagonal below kFlat is flat; a point
// set that spans less than kSpan in some direction is flat (start_simplex).
constexpr double kBeyond = 1e-11;
constexpr double kFlat = 1e-12;
constexpr double kSpan = 1e-10;

// A set of point indices below kMaxPoints as a bit mask: ridges compare as two words.
constexpr int kMaxPoints = 128;
struct IndexSet {
  std::uint64_t low = 0, high = 0;
  void insert(int i) { (i < 64 ? low : high) |= std::uint64_t{1} << (i & 63); }
  IndexSet without(int i) const {
    IndexSet s = *this;
    (i < 64 ? s.low : s.high) &= ~(std::uint64_t{1} << (i & 63));
    return s;
  }
  bool contains(int i) const { return (((i < 64 ? low : high) >> (i & 63)) & 1U) != 0; }
  bool operator==(const IndexSet& o) const { return low == o.low && high == o.high; }
  bool operator!=(const IndexSet& o) const { return !(*this == o); }
  bool operator<(const IndexSet& o) const { return std::tie(high, low) < std::tie(o.high, o.low); }
};

template <int D>
class ExpandingPolytope {
 public:
  using Vector = Eigen::Matrix<double, D, 1>;
  // At most kMaxPoints columns: fixed storage, no allocation per call.
  using Points = Eigen::Matrix<double, D, Eigen::Dynamic, Eigen::ColMajor, D, kMaxPoints>;
  using Heights = Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxPoints>;

  // Buffers kept per thread between calls (their capacity; the contents are reset).
  struct Workspace;

  // scale: the largest column norm of points (computed once, by the caller).
  ExpandingPolytope(const Eigen::MatrixXd& points, double scale, Workspace* workspace)
      : points_(points),
        count_(static_cast<int>(points.cols())),
        scale_(scale),
        beyond_(kBeyond * scale_),
        facets_(workspace->facets),
        seen_(workspace->seen),
        horizon_(workspace->horizon),
        table_(workspace->table),
        normals_(workspace->normals),
        vertex_points_(workspace->vertex_points),
        offsets_(workspace->offsets),
        heights_(workspace->heights) {
    facets_.clear();
  }

  std::optional<ExpandingPolytopeResult> run() {
    // (Squares of the coordinates must not overflow: callers scale the set, as the quality does.)
    if (count_ < D + 1 || count_ > kMaxPoints || !(scale_ > 0.0) || !std::isfinite(scale_ * scale_))
      return std::nullopt;
    if (!start_simplex()) return std::nullopt;
    Heights heights;
    for (int step = 0; step <= count_; ++step) {
      // The live facet of smallest offset (a scan: cheaper than a heap at these sizes).
      int nearest = -1;
      for (int f = 0; f < static_cast<int>(facets_.size()); ++f)
        if (facets_[f].alive && (nearest < 0 || facets_[f].offset < facets_[nearest].offset))
          nearest = f;
      if (nearest < 0) return std::nullopt;
      Facet& facet = facets_[nearest];
      Eigen::Index support = 0;
      heights.noalias() = facet.normal.transpose() * points_;
      double height = heights.maxCoeff(&support);
      if (height < -beyond_) {  // <normal, x> = height separates the origin from the hull
        result_.min_offset = facet.offset;
        result_.origin_separated = true;
        return result_;
      }
      if (height - facet.offset <= beyond_) {
        // The answer's plane from its own vertices, not from the rotations that built it.
        if (!plane_through(facet.vertices, &facet.normal, &facet.offset)) return std::nullopt;
        heights.noalias() = facet.normal.transpose() * points_;
        height = heights.maxCoeff(&support);
      }
      if (height - facet.offset <= beyond_) {
        if (!certified()) return std::nullopt;
        result_.min_offset = facet.offset;
        result_.facets_final = static_cast<int>(
            std::count_if(facets_.begin(), facets_.end(), [](const Facet& x) { return x.alive; }));
        return result_;
      }
      // A support point strictly beyond a facet cannot be a vertex already (rounding only).
      if (is_vertex_.contains(static_cast<int>(support))) return std::nullopt;
      if (!add_point(static_cast<int>(support), nearest)) return std::nullopt;
      ++result_.points_added;
    }
    return std::nullopt;  // more additions than points: inconsistent under rounding
  }

 private:
  struct Facet {
    std::array<int, D> vertices;    // point indices
    std::array<int, D> neighbours;  // neighbours[j]: the facet across the ridge without vertices[j]
    IndexSet vertex_set;            // the vertices as a set
    Vector normal;                  // outward unit normal
    double offset;                  // <normal, x> = offset on the plane: the origin's signed distance
    bool alive;
    int seen;                       // the add_point pass that last saw it
  };

  // The plane through `vertices` (QR of the edges), oriented with the interior point inside.
  bool plane_through(const std::array<int, D>& vertices, Vector* normal, double* offset) const {
    Eigen::Matrix<double, D, D - 1> edges;
    const Vector base = points_.col(vertices[0]);
    for (int k = 1; k < D; ++k)
      edges.col(k - 1) = points_.col(vertices[static_cast<std::size_t>(k)]) - base;
    const Eigen::HouseholderQR<Eigen::Matrix<double, D, D - 1>> qr(edges);
    if (qr.matrixQR().diagonal().cwiseAbs().minCoeff() <= kFlat * scale_) return false;
    *normal = qr.householderQ() * Vector::Unit(D - 1);
    *offset = normal->dot(base);
    return orient(normal, offset);
  }

  // Flip the plane so that the interior point is on its inner side; false if it is on it.
  bool orient(Vector* normal, double* offset) const {
    const double depth = *offset - normal->dot(interior_);
    if (std::abs(depth) <= kFlat * scale_) return false;
    if (depth < 0.0) {
      *normal = -*normal;
      *offset = -*offset;
    }
    return true;
  }

  int new_facet(const std::array<int, D>& vertices, const Vector& normal, double offset) {
    Facet facet;
    facet.vertices = vertices;
    facet.neighbours.fill(-1);
    for (int v : vertices) facet.vertex_set.insert(v);
    facet.normal = normal;
    facet.offset = offset;
    facet.alive = true;
    facet.seen = -1;
    facets_.push_back(facet);
    ++result_.facets_built;
    const int index = static_cast<int>(facets_.size()) - 1;
    return index;
  }

  // The D + 1 points spanning the largest simplex greedily: the point farthest from the
  // centroid, then repeatedly the point farthest from the affine hull of those chosen
  // (pivoted modified Gram–Schmidt on all residuals at once). A set whose residual falls
  // below kSpan of the point scale is flat: the same threshold as the quality's rank test.
  bool start_simplex() {
    const Vector centroid = points_.rowwise().mean();
    Eigen::Index first = 0;
    (points_.colwise() - centroid).colwise().squaredNorm().maxCoeff(&first);
    std::array<int, D + 1> chosen{};
    chosen[0] = static_cast<int>(first);
    Points residuals = points_.colwise() - Vector(points_.col(first));
    for (int k = 0; k < D; ++k) {
      Eigen::Index best = 0;
      const double best_norm2 = residuals.colwise().squaredNorm().maxCoeff(&best);
      if (!(best_norm2 > kSpan * kSpan * scale_ * scale_)) return false;  // flat set
      const Vector direction = residuals.col(best) / std::sqrt(best_norm2);
      residuals -= direction * (direction.transpose() * residuals);
      chosen[static_cast<std::size_t>(k + 1)] = static_cast<int>(best);
    }
    interior_ = Vector::Zero();
    for (int i : chosen) interior_ += points_.col(i);
    interior_ /= static_cast<double>(D + 1);
    for (int i : chosen) is_vertex_.insert(i);
    // Facet `drop` omits chosen[drop]; across its ridge without chosen[j] lies facet j.
    for (int drop = 0; drop <= D; ++drop) {
      std::array<int, D> vertices{};
      int n = 0;
      for (int j = 0; j <= D; ++j)
        if (j != drop) vertices[static_cast<std::size_t>(n++)] = chosen[static_cast<std::size_t>(j)];
      Vector normal;
      double offset = 0.0;
      if (!plane_through(vertices, &normal, &offset)) return false;
      const int f = new_facet(vertices, normal, offset);
      n = 0;
      for (int j = 0; j <= D; ++j)
        if (j != drop) facets_[f].neighbours[static_cast<std::size_t>(n++)] = j;
    }
    return true;
  }

  // Beneath-beyond. The facets that see the point (a connected set, searched from `start`)
  // are removed; each horizon ridge (seen facet F, unseen neighbour G) is joined to the point.
  // Its plane is the one of the pencil through the ridge that contains the point,
  // l = l_F(p) l_G - l_G(p) l_F (already oriented), or the QR plane when that cancels.
  // The new facets are linked across their ridges through the point by a hash of the ridge.
  bool add_point(int point, int start) {
    const Vector p = points_.col(point);
    ++pass_;
    seen_.clear();
    seen_.push_back(start);
    facets_[start].seen = pass_;
    for (std::size_t at = 0; at < seen_.size(); ++at) {
      const Facet& facet = facets_[seen_[at]];
      for (int nb : facet.neighbours) {
        Facet& next = facets_[nb];
        if (next.seen == pass_ || !next.alive) continue;
        if (next.normal.dot(p) - next.offset > beyond_) {
          next.seen = pass_;
          seen_.push_back(nb);
        }
      }
    }
    horizon_.clear();
    for (int f : seen_)
      for (int j = 0; j < D; ++j) {
        const int g = facets_[f].neighbours[static_cast<std::size_t>(j)];
        if (facets_[g].seen != pass_) horizon_.push_back({f, j, g});
      }
    if (horizon_.empty()) return false;
    std::size_t slots = 16;
    while (slots < 2 * horizon_.size() * D) slots *= 2;
    if (table_.size() < slots) table_.resize(slots);
    for (std::size_t q = 0; q < slots; ++q) table_[q].facet = -1;
    int unmatched = 0;
    for (const HorizonRidge& h : horizon_) {
      const Facet& seen_facet = facets_[h.seen];
      const Facet& kept = facets_[h.kept];
      std::array<int, D> vertices = seen_facet.vertices;
      vertices[static_cast<std::size_t>(h.position)] = point;
      const double a = seen_facet.normal.dot(p) - seen_facet.offset;  // > 0
      const double b = kept.normal.dot(p) - kept.offset;              // <= beyond
      Vector normal = a * kept.normal - b * seen_facet.normal;
      double offset = a * kept.offset - b * seen_facet.offset;
      const double length = normal.norm();
      if (length > 1e-3 * (std::abs(a) + std::abs(b))) {
        normal /= length;
        offset /= length;
        if (!orient(&normal, &offset)) return false;
      } else if (!plane_through(vertices, &normal, &offset)) {
        return false;
      }
      const int n = new_facet(vertices, normal, offset);
      Facet& created = facets_[n];  // (facets_ may have moved: re-fetch the others by index)
      created.neighbours[static_cast<std::size_t>(h.position)] = h.kept;
      bool relinked = false;
      for (int& back : facets_[h.kept].neighbours)
        if (back == h.seen) {
          back = n;
          relinked = true;
          break;
        }
      if (!relinked) return false;
      for (int k = 0; k < D; ++k) {
        if (k == h.position) continue;
        const IndexSet ridge = created.vertex_set.without(created.vertices[static_cast<std::size_t>(k)]);
        std::size_t slot = (ridge.low * 0x9E3779B97F4A7C15ULL ^ ridge.high * 0xC2B2AE3D27D4EB4FULL) >> 40;
        for (;; ++slot) {
          slot &= slots - 1;
          Slot& entry = table_[slot];
          if (entry.facet < 0) {  // empty: wait for the partner
            entry = {ridge, n, k};
            ++unmatched;
            break;
          }
          if (entry.ridge == ridge && entry.position >= 0) {
            Facet& partner = facets_[entry.facet];
            if (partner.neighbours[static_cast<std::size_t>(entry.position)] != -1) return false;
            partner.neighbours[static_cast<std::size_t>(entry.position)] = n;
            facets_[n].neighbours[static_cast<std::size_t>(k)] = entry.facet;
            entry.position = -1;  // matched: a third facet on this ridge is an error
            --unmatched;
            break;
          }
          if (entry.ridge == ridge) return false;
        }
      }
    }
    if (unmatched != 0) return false;
    for (int f : seen_) facets_[f].alive = false;
    is_vertex_.insert(point);
    return true;
  }

  // A closed surface (each facet's neighbours alive; the links are symmetric by construction,
  // and add_point fails on a ridge without exactly two facets) whose facets pass
  // through their own vertices and have every vertex on their inner side is the boundary of
  // the vertices' hull. The all-pairs side test is one matrix product.
  bool certified() {
    std::vector<int> vertices;
    for (int i = 0; i < count_; ++i)
      if (is_vertex_.contains(i)) vertices.push_back(i);
    std::vector<int> live;
    for (int f = 0; f < static_cast<int>(facets_.size()); ++f) {
      const Facet& facet = facets_[f];
      if (!facet.alive) continue;
      live.push_back(f);
      for (int nb : facet.neighbours)  // (add_point links both sides of every ridge)
        if (nb < 0 || !facets_[nb].alive) return false;
      for (int v : facet.vertices)
        if (std::abs(facet.normal.dot(points_.col(v)) - facet.offset) > beyond_) return false;
    }
    const Eigen::Index nf = static_cast<Eigen::Index>(live.size());
    const Eigen::Index nv = static_cast<Eigen::Index>(vertices.size());
    normals_.resize(D, nf);
    offsets_.resize(nf);
    for (Eigen::Index k = 0; k < nf; ++k) {
      normals_.col(k) = facets_[live[static_cast<std::size_t>(k)]].normal;
      offsets_(k) = facets_[live[static_cast<std::size_t>(k)]].offset;
    }
    vertex_points_.resize(D, nv);
    for (Eigen::Index k = 0; k < nv; ++k) vertex_points_.col(k) = points_.col(vertices[static_cast<std::size_t>(k)]);
    heights_.noalias() = normals_.transpose() * vertex_points_;
    return ((heights_.colwise() - offsets_).array() <= beyond_).all();
  }

  struct HorizonRidge {
    int seen, position, kept;  // the ridge of `seen` without vertices[position]; `kept` across it
  };
  struct Slot {
    IndexSet ridge;
    int facet = -1, position = -1;
  };

  const Points points_;
  const int count_;
  const double scale_, beyond_;
  IndexSet is_vertex_;
  Vector interior_ = Vector::Zero();
  std::vector<Facet>& facets_;
  std::vector<int>& seen_;
  std::vector<HorizonRidge>& horizon_;
  std::vector<Slot>& table_;
  Eigen::Matrix<double, D, Eigen::Dynamic>& normals_;
  Points& vertex_points_;
  Eigen::VectorXd& offsets_;
  Eigen::MatrixXd& heights_;
  int pass_ = 0;
  ExpandingPolytopeResult result_;

 public:
  struct Workspace {
    std::vector<Facet> facets;
    std::vector<int> seen;
    std::vector<HorizonRidge> horizon;
    std::vector<Slot> table;
    Eigen::Matrix<double, D, Eigen::Dynamic> normals;
    Points vertex_points;
    Eigen::VectorXd offsets;
    Eigen::MatrixXd heights;
  };
};

// The search in dimension D on `points` (at most kMaxPoints columns) whose largest column
// norm is `scale`; each thread keeps its own buffers between calls.
template <int D>
std::optional<ExpandingPolytopeResult> run(const Eigen::MatrixXd& points, double scale) {
  if (points.cols() > kMaxPoints) return std::nullopt;
  thread_local typename ExpandingPolytope<D>::Workspace workspace;
  return ExpandingPolytope<D>(points, scale, &workspace).run();
}

extern template std::optional<ExpandingPolytopeResult> run<3>(const Eigen::MatrixXd&, double);
extern template std::optional<ExpandingPolytopeResult> run<4>(const Eigen::MatrixXd&, double);
extern template std::optional<ExpandingPolytopeResult> run<5>(const Eigen::MatrixXd&, double);
extern template std::optional<ExpandingPolytopeResult> run<6>(const Eigen::MatrixXd&, double);

}  // namespace gpis::grasp::expanding_polytope_detail
