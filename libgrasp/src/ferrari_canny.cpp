// Ferrari–Canny L1 quality and the exact circular-cone quality (eqs. 15–21).
#include "gpis/grasp/ferrari_canny.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include "gpis/grasp/expanding_polytope.h"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace gpis::grasp {
namespace {

constexpr double kPi = 3.14159265358979323846;

int wrench_dim(int dim) { return dim == 2 ? 3 : 6; }

void check_torque_scale(double s) {
  if (!std::isfinite(s) || s <= 0.0)
    throw usage_error("ferrari-canny: torque scale must be finite and > 0 (got " +
                      std::to_string(s) + ")");
}

// The point of conv(columns) nearest the origin (Wolfe 1976), exact up to rounding. MaxDim
// bounds the points' dimension so that the corral (at most dim + 1 points) lives on the stack
// (wrench spaces: 3 and 6); Eigen::Dynamic for any dimension.
template <int MaxDim>
Eigen::VectorXd min_norm_point_bounded(const Eigen::MatrixXd& points) {
  constexpr int MaxCorral = MaxDim == Eigen::Dynamic ? Eigen::Dynamic : MaxDim + 1;
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, MaxDim, 1>;
  using Weights = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, MaxCorral, 1>;
  using Indices = Eigen::Matrix<Eigen::Index, Eigen::Dynamic, 1, 0, MaxCorral, 1>;
  using Corral = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, MaxDim, MaxCorral>;
  const Eigen::Index count = points.cols(), dim = points.rows();
  const Eigen::VectorXd norms2 = points.colwise().squaredNorm();
  const double scale2 = norms2.maxCoeff();
  if (scale2 == 0.0) return Eigen::VectorXd::Zero(dim);
  Eigen::Index start = 0;
  norms2.minCoeff(&start);
  // Wolfe's algorithm: a corral S (affinely independent), convex weights on S, and x their
  // combination; major cycles add the most violating point, minor cycles move to the affine
  // minimum-norm point of S, dropping points whose weight reaches zero.
  Indices corral(1);
  corral(0) = start;
  Weights weights = Weights::Ones(1);
  Vector x = points.col(start);
  Eigen::VectorXd products(count);
  const int max_iterations = 100 + 20 * static_cast<int>(count);
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    const double xx = x.squaredNorm();
    if (xx <= 1e-30 * scale2) return Eigen::VectorXd::Zero(dim);
    Eigen::Index entering = 0;
    products.noalias() = points.transpose() * x;
    const double lowest = products.minCoeff(&entering);
    // |x| and lowest / |x| bound d(0, conv) from above and below (duality): stop when
    // they agree to 1e-13 of the point scale.
    if (xx - lowest <= 1e-13 * std::sqrt(xx * scale2)) return x;
    if ((corral.array() == entering).any() || corral.size() > dim)
      return x;  // rounding stall: x is optimal to working precision
    const Eigen::Index grown = corral.size() + 1;
    corral.conservativeResize(grown);
    corral(grown - 1) = entering;
    weights.conservativeResize(grown);
    weights(grown - 1) = 0.0;
    for (;;) {  // minor cycle
      const Eigen::Index k = corral.size();
      Corral corral_points(dim, k);
      for (Eigen::Index c = 0; c < k; ++c) corral_points.col(c) = points.col(corral(c));
      // Affine minimum-norm point of the corral: x = p_0 + E beta with E = [p_k - p_0],
      // beta the least-squares solution of E beta = -p_0 (QR of E: conditioning of E, not
      // of E^T E, which matters for thin simplices), alpha = (1 - sum beta, beta).
      Weights alpha(k);
      if (k == 1) {
        alpha(0) = 1.0;
      } else {
        const Corral edges = corral_points.rightCols(k - 1).colwise() - corral_points.col(0);
        const Vector minus_first = -corral_points.col(0);
        const Weights beta = edges.colPivHouseholderQr().solve(minus_first);
        if (!beta.allFinite()) return x;
        alpha(0) = 1.0 - beta.sum();
        alpha.tail(k - 1) = beta;
      }
      if (alpha.minCoeff() > 1e-12) {
        weights = alpha;
        x.noalias() = corral_points * alpha;
        break;
      }
      // Move from the current weights towards alpha until the first weight hits zero.
      double theta = 1.0;
      for (Eigen::Index c = 0; c < k; ++c)
        if (alpha(c) <= 1e-12) theta = std::min(theta, weights(c) / (weights(c) - alpha(c)));
      const Weights moved = (1.0 - theta) * weights + theta * alpha;
      Eigen::Index lightest = 0;
      moved.minCoeff(&lightest);
      // Every minor cycle drops at least the lightest point (rounding can leave all of them
      // above the threshold, which would cycle for ever), so it ends within |corral| cycles.
      Eigen::Index kept = 0;
      for (Eigen::Index c = 0; c < k; ++c)
        if (moved(c) > 1e-14 && c != lightest) {
          corral(kept) = corral(c);
          weights(kept) = moved(c);
          ++kept;
        }
      if (kept == 0) return x;
      corral.conservativeResize(kept);
      weights.conservativeResize(kept);
      weights /= weights.sum();
      x.setZero();
      for (Eigen::Index c = 0; c < kept; ++c) x += weights(c) * points.col(corral(c));
    }
  }
  return x;
}

Eigen::VectorXd min_norm_point(const Eigen::MatrixXd& points) {
  if (points.cols() == 0) throw usage_error("min_norm_point: empty point set");
  if (!points.allFinite()) throw usage_error("min_norm_point: non-finite point");
  return points.rows() <= 6 ? min_norm_point_bounded<6>(points) : min_norm_point_bounded<Eigen::Dynamic>(points);
}

// Where Qhull writes its messages: never stdout/stderr.
FILE* qhull_sink() {
  static FILE* sink = [] {
    FILE* file = std::fopen("/dev/null", "w");
    return file != nullptr ? file : std::tmpfile();  // no /dev/null: an anonymous file
  }();
  return sink;
}

double max_column_norm(const Eigen::MatrixXd& points) {
  return points.cols() == 0 ? 0.0 : points.colwise().norm().maxCoeff();
}

// Minimum facet offset of the hull of a full-dimensional set (the signed distance of the
// origin to each facet plane, positive on the inner side) and that facet's outward unit
// normal. Qhull runs without pre-merging first ("Q0", about 5x faster on the coplanar
// wrench polygons of 3-D grasps); if that reports a precision error it reruns with its
// default merging. Returns false if both fail.
bool qhull_min_facet_offset(const Eigen::MatrixXd& points, double* min_offset,
                            Eigen::VectorXd* min_normal = nullptr) {
  const int dim = static_cast<int>(points.rows());
  const int count = static_cast<int>(points.cols());
  FILE* sink = qhull_sink();
  for (const char* options : {"qhull Qt Q0", "qhull Qt"}) {
    std::vector<coordT> coordinates(points.data(), points.data() + points.size());
    std::vector<char> command(options, options + std::char_traits<char>::length(options) + 1);
    qhT qh_storage;
    qhT* qh = &qh_storage;  // the FORALLfacets macro expects this name
    qh_zero(qh, sink);
    const int exit_code =
        qh_new_qhull(qh, dim, count, coordinates.data(), False, command.data(), nullptr, sink);
    bool ok = exit_code == 0;
    if (ok) {
      double lowest = std::numeric_limits<double>::infinity();
      facetT* facet = nullptr;
      FORALLfacets {
        // Facet hyperplane: <normal, x> + offset = 0 with the normal pointing outwards, so
        // the origin is at signed distance -offset on the inner side (eq. 16).
        if (-facet->offset < lowest) {
          lowest = -facet->offset;
          if (min_normal != nullptr)
            *min_normal = Eigen::Map<const Eigen::VectorXd>(facet->normal, dim);
        }
      }
      ok = std::isfinite(lowest);
      *min_offset = lowest;
    }
    qh_freeqhull(qh, !qh_ALL);
    int current_long = 0, total_long = 0;
    qh_memfreeshort(qh, &current_long, &total_long);
    if (ok) return true;
  }
  return false;
}

// Facet enumeration in R^3: every plane through three affinely independent points with all
// points on one side is a facet plane (its intersection with the hull contains a triangle),
// and every facet of a 3-polytope contains three such vertices. Returns false if the set is
// flat (no plane has a point strictly off it).
bool enumerated_min_facet_offset(const Eigen::MatrixXd& points, double scale,
                                 double* min_offset) {
  const Eigen::Index count = points.cols();
  const double side_tolerance = 1e-11 * scale;
  const double area_tolerance = 1e-12 * scale * scale;
  double lowest = std::numeric_limits<double>::infinity();
  bool full_dimensional = false;
  for (Eigen::Index i = 0; i < count; ++i) {
    const Eigen::Vector3d pi = points.col(i);
    for (Eigen::Index j = i + 1; j < count; ++j) {
      const Eigen::Vector3d eij = points.col(j) - pi;
      for (Eigen::Index k = j + 1; k < count; ++k) {
        Eigen::Vector3d normal = eij.cross(Eigen::Vector3d(points.col(k) - pi));
        const double length = normal.norm();
        if (length <= area_tolerance) continue;
        normal /= length;
        const double offset = normal.dot(pi);
        bool above = false, below = false;
        for (Eigen::Index p = 0; p < count && !(above && below); ++p) {
          const double side = normal.dot(points.col(p).head<3>()) - offset;
          if (side > side_tolerance) above = true;
          else if (side < -side_tolerance) below = true;
        }
        if (above && below) continue;  // not a supporting plane
        if (!above && !below) continue;  // every point on this plane
        full_dimensional = true;
        // Inner side below: halfspace <normal, x> <= offset, the origin at distance offset.
        lowest = std::min(lowest, below ? offset : -offset);
      }
    }
  }
  *min_offset = lowest;
  return full_dimensional;
}

bool full_rank(const Eigen::MatrixXd& points, double scale) {
  const Eigen::MatrixXd centred = points.colwise() - points.rowwise().mean();
  if (centred.cols() < centred.rows() + 1) return false;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(centred);
  const Eigen::VectorXd sigma = svd.singularValues();
  return sigma.size() == centred.rows() && sigma(sigma.size() - 1) > 1e-10 * scale;
}

// The quality of a set whose origin is not strictly inside a full hull: -d(0, W), or 0 when
// the origin is (numerically) in W.
QualityResult outside_quality(const Eigen::MatrixXd& wrenches, double scale,
                              const std::string& status) {
  const double distance = distance_to_hull(wrenches);
  QualityResult result;
  result.quality = distance <= 1e-12 * scale ? 0.0 : -distance;
  result.force_closure = false;
  result.status = status;
  return result;
}

}  // namespace

Eigen::MatrixXd primitive_wrenches(const Grasp& g, const FerrariCannyOptions& options) {
  g.validate();
  check_torque_scale(options.torque_scale);
  const double s = options.torque_scale;
  const double tau = g.friction;
  const int m = g.num_contacts();
  if (g.dim == 2) {
    Eigen::MatrixXd w(3, 2 * m);
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector2d n = g.normals[i], r = g.contacts[i] - g.center_of_mass;
      const Eigen::Vector2d t(-n.y(), n.x());  // J n
      for (int e = 0; e < 2; ++e) {
        const Eigen::Vector2d f = n + (e == 0 ? tau : -tau) * t;
        w.col(2 * i + e) << f, s * (r.x() * f.y() - r.y() * f.x());
      }
    }
    if (options.edges == EdgeNormalisation::UnitEdge) w /= std::sqrt(1.0 + tau * tau);
    return w;
  }
  const int l = options.cone_edges;
  if (l < 3) throw usage_error("ferrari-canny: cone edges must be >= 3 (got " + std::to_string(l) + ")");
  // Soft finger: W_i = {(f, s (r × f + t n)) : f in the l-edge cone, |t| <= gamma}, the hull of
  // the 2l points (f_e, s (r × f_e ± gamma n)); point contacts: the l points (f_e, s r × f_e).
  const double gamma = g.torsion;
  const int per_contact = gamma > 0.0 ? 2 * l : l;
  Eigen::MatrixXd w(6, m * per_contact);
  for (int i = 0; i < m; ++i) {
    const Eigen::Vector3d n = g.normals[i], r = g.contacts[i] - g.center_of_mass;
    const TangentFrame frame = tangent_frame(n);
    const Eigen::Vector3d &t1 = frame.t1, &t2 = frame.t2;
    for (int e = 0; e < l; ++e) {
      const double angle = 2.0 * kPi * e / l;
      const Eigen::Vector3d f = n + tau * (std::cos(angle) * t1 + std::sin(angle) * t2);
      const Eigen::Vector3d torque = r.cross(f);
      if (gamma > 0.0) {
        w.col(i * per_contact + 2 * e) << f, s * (torque + gamma * n);
        w.col(i * per_contact + 2 * e + 1) << f, s * (torque - gamma * n);
      } else {
        w.col(i * per_contact + e) << f, s * torque;
      }
    }
  }
  if (options.edges == EdgeNormalisation::UnitEdge) w /= std::sqrt(1.0 + tau * tau);
  return w;
}

double distance_to_hull(const Eigen::MatrixXd& points) { return min_norm_point(points).norm(); }

namespace {
// wrench_set_quality on a set divided by its largest wrench norm: the set's scale is 1 (the
// relative tolerances below are of it).
QualityResult unit_scale_quality(const Eigen::MatrixXd& wrenches, HullMethod method) {
  const Eigen::Index dim = wrenches.rows();
  constexpr double scale = 1.0;
  const bool enumerate =
      method == HullMethod::Enumerate ||
      (method == HullMethod::Automatic && dim == 3 && wrenches.cols() <= 16);
  double min_offset = 0.0;
  if (enumerate) {
    if (!enumerated_min_facet_offset(wrenches, scale, &min_offset))
      return outside_quality(wrenches, scale, "degenerate");
  } else {
    // A certified expanding polytope with a positive offset proves force closure on its own;
    // any result of it proves a full-dimensional set (its starting simplex).
    std::optional<ExpandingPolytopeResult> expanded;
    if (method != HullMethod::Qhull) {
      expanded = expanding_polytope_min_offset(wrenches, scale);
      if (expanded && !expanded->origin_separated && expanded->min_offset > 1e-12 * scale)
        return {expanded->min_offset, true, "force_closure"};
    }
    if (!expanded && !full_rank(wrenches, scale))
      return outside_quality(wrenches, scale, "degenerate");
    // The origin outside the hull needs no hull: q = -d(0, W) (cheap, Wolfe).
    const double distance = distance_to_hull(wrenches);
    if (distance > 1e-12 * scale) return {-distance, false, "not_force_closure"};
    if (expanded && !expanded->origin_separated) {
      min_offset = expanded->min_offset;
    } else if (!qhull_min_facet_offset(wrenches, &min_offset)) {
      return outside_quality(wrenches, scale, "qhull_failed");
    }
  }
  const double tolerance = 1e-12 * scale;
  if (min_offset > tolerance) return {min_offset, true, "force_closure"};
  if (min_offset >= -tolerance) return {0.0, false, "not_force_closure"};  // on the boundary
  return outside_quality(wrenches, scale, "not_force_closure");
}
}  // namespace

QualityResult wrench_set_quality(const Eigen::MatrixXd& wrenches, HullMethod method) {
  if (wrenches.cols() == 0 || wrenches.rows() == 0) throw usage_error("wrench set is empty");
  if (!wrenches.allFinite()) throw usage_error("wrench set has a non-finite entry");
  if (method == HullMethod::Enumerate && wrenches.rows() != 3)
    throw usage_error("hull enumeration needs a 3-D wrench space (2-D grasps)");
  const double scale = wrenches.colwise().stableNorm().maxCoeff();
  if (!std::isfinite(scale)) throw usage_error("wrench set: a wrench's norm overflows a double");
  if (scale == 0.0) return {0.0, false, "degenerate"};
  // q is positively homogeneous, q(s W) = s q(W): the hull work runs on W / s, whose norms are
  // at most 1, so no square or product of entries overflows.
  QualityResult result = unit_scale_quality(wrenches / scale, method);
  result.quality *= scale;
  return result;
}

QualityResult ferrari_canny(const Grasp& g, const FerrariCannyOptions& options) {
  return wrench_set_quality(primitive_wrenches(g, options), options.hull_method);
}

// ---------------------------------------------------------------------------------------

double support_function(const Grasp& g, const Eigen::VectorXd& u, double s) {
  const int m = g.num_contacts();
  const double tau = g.friction;
  double best = -std::numeric_limits<double>::infinity();
  if (g.dim == 2) {
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector2d n = g.normals[i], r = g.contacts[i] - g.center_of_mass;
      const Eigen::Vector2d w(u(0) - s * u(2) * r.y(), u(1) + s * u(2) * r.x());  // a + s b J r
      best = std::max(best, n.dot(w) + tau * std::abs(n.x() * w.y() - n.y() * w.x()));
    }
    return best;
  }
  const Eigen::Vector3d a = u.head<3>(), b = u.tail<3>();
  for (int i = 0; i < m; ++i) {
    const Eigen::Vector3d n = g.normals[i], r = g.contacts[i] - g.center_of_mass;
    const Eigen::Vector3d w = a + s * b.cross(r);  // eq. 20
    // Soft finger: the torsion segment {s t n : |t| <= gamma} adds s gamma |<b, n>|.
    best = std::max(best, n.dot(w) + tau * n.cross(w).norm() + s * g.torsion * std::abs(b.dot(n)));
  }
  return best;
}

namespace {

// Restarted Nelder–Mead (standard coefficients 1, 2, 0.5, 0.5) of h on the unit sphere, in
// tangent coordinates y of the current best point u0: u(y) = (u0 + T y) / |u0 + T y|.
double refine_on_sphere(const Grasp& g, double s, Eigen::VectorXd* u) {
  const Eigen::Index dim = u->size(), k = dim - 1;
  double best = support_function(g, *u, s);
  double step = 0.2;
  for (int restart = 0; restart < 60 && step > 1e-12; ++restart) {
    const Eigen::VectorXd u0 = *u;
    // Orthonormal basis of the tangent space: the last dim-1 columns of a QR of u0.
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(u0);
    const Eigen::MatrixXd tangent =
        (qr.householderQ() * Eigen::MatrixXd::Identity(dim, dim)).rightCols(k);
    auto value = [&](const Eigen::VectorXd& y) {
      const Eigen::VectorXd v = (u0 + tangent * y).normalized();
      return support_function(g, v, s);
    };
    std::vector<Eigen::VectorXd> simplex(static_cast<std::size_t>(k + 1), Eigen::VectorXd::Zero(k));
    std::vector<double> values(simplex.size());
    for (Eigen::Index c = 0; c < k; ++c) simplex[static_cast<std::size_t>(c + 1)](c) = step;
    for (std::size_t c = 0; c < simplex.size(); ++c) values[c] = value(simplex[c]);
    for (int iteration = 0; iteration < 400 * static_cast<int>(dim); ++iteration) {
      std::vector<std::size_t> order(simplex.size());
      for (std::size_t c = 0; c < order.size(); ++c) order[c] = c;
      std::sort(order.begin(), order.end(),
                [&](std::size_t p, std::size_t q) { return values[p] < values[q]; });
      const std::size_t lo = order.front(), hi = order.back(), second = order[order.size() - 2];
      double diameter = 0.0;
      for (std::size_t c = 0; c < simplex.size(); ++c)
        diameter = std::max(diameter, (simplex[c] - simplex[lo]).norm());
      if (diameter < 1e-13) break;
      Eigen::VectorXd centroid = Eigen::VectorXd::Zero(k);
      for (std::size_t c = 0; c < simplex.size(); ++c)
        if (c != hi) centroid += simplex[c];
      centroid /= static_cast<double>(k);
      const Eigen::VectorXd reflected = centroid + (centroid - simplex[hi]);
      const double f_reflected = value(reflected);
      if (f_reflected < values[lo]) {
        const Eigen::VectorXd expanded = centroid + 2.0 * (centroid - simplex[hi]);
        const double f_expanded = value(expanded);
        if (f_expanded < f_reflected) {
          simplex[hi] = expanded;
          values[hi] = f_expanded;
        } else {
          simplex[hi] = reflected;
          values[hi] = f_reflected;
        }
      } else if (f_reflected < values[second]) {
        simplex[hi] = reflected;
        values[hi] = f_reflected;
      } else {
        const bool outside = f_reflected < values[hi];
        const Eigen::VectorXd contracted = outside ? centroid + 0.5 * (reflected - centroid)
                                                   : centroid + 0.5 * (simplex[hi] - centroid);
        const double f_contracted = value(contracted);
        if (f_contracted < std::min(f_reflected, values[hi])) {
          simplex[hi] = contracted;
          values[hi] = f_contracted;
        } else {
          for (std::size_t c = 0; c < simplex.size(); ++c) {
            if (c == lo) continue;
            simplex[c] = simplex[lo] + 0.5 * (simplex[c] - simplex[lo]);
            values[c] = value(simplex[c]);
          }
        }
      }
    }
    std::size_t lo = 0;
    for (std::size_t c = 1; c < values.size(); ++c)
      if (values[c] < values[lo]) lo = c;
    double spread = 0.0;
    for (std::size_t c = 0; c < simplex.size(); ++c)
      spread = std::max(spread, (simplex[c] - simplex[lo]).norm());
    const double improvement = best - values[lo];
    if (values[lo] < best) {
      best = values[lo];
      *u = (u0 + tangent * simplex[lo]).normalized();
    }
    // Restart around the best point with a simplex matched to the last one's size; stop
    // once a restart neither moves nor improves.
    step = std::max(spread, 1e-3 * step);
    if (improvement <= 1e-15 * (1.0 + std::abs(best)) && spread < 1e-9) break;
  }
  return best;
}


// h_{S(g)} as a max of pieces <linear, u> + tau |cone u| (eqs. 19–20): in 3-D one piece per
// contact with w = A u, A = [I, -s [r]x], linear = A^T n, cone = [n]x A; in 2-D two linear
// pieces per contact (the two cone edges, |n x w| split by sign), cone empty.
// Soft finger: + gamma |<torsion, u>| with torsion = (0, s n).
struct SupportPiece {
  Eigen::VectorXd linear;
  Eigen::MatrixXd cone;
  double tau = 0.0;
  Eigen::VectorXd torsion;  // empty for point contacts
  double value(const Eigen::VectorXd& u) const {
    return linear.dot(u) + (cone.rows() > 0 ? tau * (cone * u).norm() : 0.0) +
           (torsion.size() > 0 ? std::abs(torsion.dot(u)) : 0.0);
  }
  Eigen::VectorXd gradient(const Eigen::VectorXd& u) const {
    Eigen::VectorXd g = linear;
    if (torsion.size() > 0) g += (torsion.dot(u) >= 0.0 ? 1.0 : -1.0) * torsion;
    if (cone.rows() == 0) return g;
    const Eigen::VectorXd mu = cone * u;
    const double length = mu.norm();
    return length > 0.0 ? Eigen::VectorXd(g + tau * cone.transpose() * mu / length) : g;
  }
};

std::vector<SupportPiece> support_pieces(const Grasp& g, double s) {
  std::vector<SupportPiece> pieces;
  for (int i = 0; i < g.num_contacts(); ++i) {
    if (g.dim == 2) {
      const Eigen::Vector2d n = g.normals[i], r = g.contacts[i] - g.center_of_mass;
      Eigen::MatrixXd a(2, 3);
      a << 1, 0, -s * r.y(), 0, 1, s * r.x();  // w = a + s b J r
      const Eigen::Vector2d t(-n.y(), n.x());
      for (double sign : {1.0, -1.0}) {
        SupportPiece piece;
        piece.linear = a.transpose() * (n + sign * g.friction * t);
        pieces.push_back(piece);
      }
    } else {
      const Eigen::Vector3d n = g.normals[i], r = g.contacts[i] - g.center_of_mass;
      auto skew = [](const Eigen::Vector3d& v) {
        Eigen::Matrix3d m;
        m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
        return m;
      };
      Eigen::MatrixXd a(3, 6);
      a << Eigen::Matrix3d::Identity(), -s * skew(r);  // w = a + s b x r
      SupportPiece piece;
      piece.linear = a.transpose() * n;
      piece.cone = skew(n) * a;
      piece.tau = g.friction;
      if (g.torsion > 0.0) {
        piece.torsion = Eigen::VectorXd::Zero(6);
        piece.torsion.tail<3>() = s * g.torsion * n;
      }
      pieces.push_back(piece);
    }
  }
  return pieces;
}

double max_piece(const std::vector<SupportPiece>& pieces, const Eigen::VectorXd& u) {
  double best = -std::numeric_limits<double>::infinity();
  for (const auto& piece : pieces) best = std::max(best, piece.value(u));
  return best;
}

// Epsilon-steepest descent for the finite minimax on the sphere (Demyanov's method): the
// direction is minus the minimum-norm element of the convex hull of the tangential gradients
// of the pieces within eps of the max (Wolfe's algorithm); eps shrinks when no descent is
// found. Converges to a Clarke-stationary point of h on the sphere.
double descend_on_sphere(const std::vector<SupportPiece>& pieces, double scale,
                         Eigen::VectorXd* u) {
  double value = max_piece(pieces, *u);
  double eps = 1e-2 * scale;
  double step = 0.1;
  for (int iteration = 0; iteration < 5000 && eps > 1e-15 * scale; ++iteration) {
    std::vector<Eigen::VectorXd> active;
    for (const auto& piece : pieces) {
      if (piece.value(*u) < value - eps) continue;
      Eigen::VectorXd gradient = piece.gradient(*u);
      gradient -= gradient.dot(*u) * *u;  // tangential part
      active.push_back(gradient);
    }
    Eigen::MatrixXd gradients(u->size(), static_cast<Eigen::Index>(active.size()));
    for (std::size_t c = 0; c < active.size(); ++c)
      gradients.col(static_cast<Eigen::Index>(c)) = active[c];
    const Eigen::VectorXd direction = -min_norm_point(gradients);
    const double length2 = direction.squaredNorm();
    if (length2 <= 1e-24 * scale * scale) {
      eps *= 0.1;  // eps-stationary: look closer
      continue;
    }
    bool moved = false;
    for (int search = 0; search < 60; ++search, step *= 0.5) {
      const Eigen::VectorXd trial = (*u + step * direction).normalized();
      const double trial_value = max_piece(pieces, trial);
      if (trial_value <= value - 1e-4 * step * length2) {
        *u = trial;
        value = trial_value;
        moved = true;
        break;
      }
    }
    if (moved) {
      step = std::min(1.0, 4.0 * step);
    } else {
      eps *= 0.1;
      step = 0.1;
    }
  }
  return value;
}

}  // namespace

QualityResult exact_quality(const Grasp& g, const ExactQualityOptions& options) {
  g.validate();
  check_torque_scale(options.torque_scale);
  const double s = options.torque_scale;
  const int dim = wrench_dim(g.dim);
  const int samples =
      options.direction_samples > 0 ? options.direction_samples : (g.dim == 2 ? 4000 : 40000);
  // Degeneracy and tolerances from the primitive wrenches of the 2-edge / 8-edge cone, which
  // span the same affine subspace as the circular cones.
  FerrariCannyOptions polytope;
  polytope.torque_scale = s;
  const Eigen::MatrixXd wrenches = primitive_wrenches(g, polytope);
  const double scale = max_column_norm(wrenches);
  const std::vector<SupportPiece> pieces = support_pieces(g, s);

  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  // Keep the best few sampled directions as starting points (plus the coordinate axes).
  const int keep = std::max(1, options.refinements);
  std::vector<std::pair<double, Eigen::VectorXd>> starts;
  auto offer = [&](const Eigen::VectorXd& u) {
    const double h = support_function(g, u, s);
    if (static_cast<int>(starts.size()) < keep) {
      starts.emplace_back(h, u);
    } else {
      auto worst = std::max_element(starts.begin(), starts.end(),
                                    [](const auto& p, const auto& q) { return p.first < q.first; });
      if (h < worst->first) *worst = {h, u};
    }
  };
  for (int axis = 0; axis < dim; ++axis) {
    offer(Eigen::VectorXd::Unit(dim, axis));
    offer(-Eigen::VectorXd::Unit(dim, axis));
  }
  Eigen::VectorXd u(dim);
  for (int sample = 0; sample < samples; ++sample) {
    for (int c = 0; c < dim; ++c) u(c) = normal(rng);
    const double length = u.norm();
    if (length == 0.0) continue;
    offer(u / length);
  }
  double best = std::numeric_limits<double>::infinity();
  for (auto& start : starts) {
    Eigen::VectorXd direction = start.second;
    descend_on_sphere(pieces, scale, &direction);
    refine_on_sphere(g, s, &direction);
    // The value reported is eq. 20 itself at the final direction (an upper bound on q).
    best = std::min(best, support_function(g, direction.normalized(), s));
  }
  QualityResult result;
  result.quality = std::abs(best) <= 1e-12 * scale ? 0.0 : best;
  result.force_closure = result.quality > 0.0;
  result.status = result.force_closure ? "force_closure" : "not_force_closure";
  if (!full_rank(wrenches, scale)) {
    result.force_closure = false;
    result.quality = std::min(result.quality, 0.0);
    result.status = "degenerate";
  }
  return result;
}

}  // namespace gpis::grasp
