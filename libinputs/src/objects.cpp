// The bundled objects and their signed distance functions (objects.h).
#include "gpis/inputs/objects.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <utility>

#include "gpis/error.h"
#include "shapes.h"

namespace gpis::inputs {
namespace detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---- exact primitives (value and outward unit gradient) ----

// Unit vector along v, or `fallback` when v is (numerically) zero.
Vec3 unit_or(const Vec3& v, const Vec3& fallback) {
  const double n = v.norm();
  return n > 1e-300 ? Vec3(v / n) : fallback;
}

// Capsule: distance to the segment [a, b] minus the radius (a stadium in 2-D).
SdfFunction capsule(Vec3 a, Vec3 b, double radius) {
  return [=](const Vec3& p, Vec3* g) {
    const Vec3 ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    const Vec3 d = p - (a + t * ab);
    if (g) *g = unit_or(d, Vec3(-ab.y(), ab.x(), 0.0).normalized());
    return d.norm() - radius;
  };
}

// Ball (circle in 2-D when the z of p and c are 0).
SdfFunction ball(Vec3 c, double radius) {
  return [=](const Vec3& p, Vec3* g) {
    const Vec3 d = p - c;
    if (g) *g = unit_or(d, Vec3::UnitX());
    return d.norm() - radius;
  };
}

// Planar annulus centred at c: max(r - outer, inner - r), exact.
SdfFunction annulus(Vec3 c, double inner, double outer) {
  return [=](const Vec3& p, Vec3* g) {
    const Vec3 d = p - c;
    const Vec3 u = unit_or(d, Vec3::UnitX());
    const double r = d.norm();
    const double f_outer = r - outer, f_inner = inner - r;
    if (g) *g = f_outer >= f_inner ? u : Vec3(-u);
    return std::max(f_outer, f_inner);
  };
}

// Axis-aligned box with centre c and half extents h, exact.
SdfFunction box(Vec3 c, Vec3 h) {
  return [=](const Vec3& p, Vec3* g) {
    const Vec3 d = p - c;
    const Vec3 q = d.cwiseAbs() - h;
    const Vec3 sign = d.unaryExpr([](double v) { return v < 0.0 ? -1.0 : 1.0; });
    const Vec3 q_out = q.cwiseMax(0.0);
    const double outside = q_out.norm();
    Eigen::Index axis = 0;
    const double qmax = q.maxCoeff(&axis);
    if (outside > 0.0) {
      if (g) *g = q_out.cwiseProduct(sign) / outside;
      return outside;
    }
    if (g) *g = sign(axis) * Vec3::Unit(axis);
    return qmax;
  };
}

// Cylinder with its axis along z: centre c, radius r, half height hh, exact.
SdfFunction cylinder_z(Vec3 c, double r, double hh) {
  return [=](const Vec3& p, Vec3* g) {
    const Vec3 d = p - c;
    const double rho = std::hypot(d.x(), d.y());
    const Vec3 radial = unit_or(Vec3(d.x(), d.y(), 0.0), Vec3::UnitX());
    const double zs = d.z() < 0.0 ? -1.0 : 1.0;
    const double a = rho - r, b = std::abs(d.z()) - hh;
    if (a > 0.0 || b > 0.0) {
      const double ao = std::max(a, 0.0), bo = std::max(b, 0.0);
      const double n = std::hypot(ao, bo);
      if (g) *g = (ao * radial + bo * zs * Vec3::UnitZ()) / n;
      return n;
    }
    if (g) *g = a >= b ? radial : Vec3(zs * Vec3::UnitZ());
    return std::max(a, b);
  };
}

// Torus whose axis is y (its ring lies in the xz-plane): centre c, major radius
// R (centre of the tube), minor radius r (tube), exact.
SdfFunction torus_y(Vec3 c, double major, double minor) {
  return [=](const Vec3& p, Vec3* g) {
    const Vec3 d = p - c;
    const Vec3 radial = unit_or(Vec3(d.x(), 0.0, d.z()), Vec3::UnitX());
    const Vec3 ring_point = major * radial;  // nearest point of the tube's centre circle
    const Vec3 e = d - ring_point;
    if (g) *g = unit_or(e, radial);
    return e.norm() - minor;
  };
}

// Signed distance to a simple closed polygon (vertices in order, 2-D, z = 0):
// exact, sign by the even-odd rule.
SdfFunction polygon(std::vector<Eigen::Vector2d> vertices) {
  auto v = std::make_shared<const std::vector<Eigen::Vector2d>>(std::move(vertices));
  return [v](const Vec3& p3, Vec3* g) {
    const Eigen::Vector2d p = p3.head<2>();
    const auto& V = *v;
    const std::size_t n = V.size();
    double best = std::numeric_limits<double>::infinity();
    Eigen::Vector2d best_d(1.0, 0.0), best_edge_normal(1.0, 0.0);
    bool inside = false;
    for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
      const Eigen::Vector2d& a = V[j];
      const Eigen::Vector2d& b = V[i];
      const Eigen::Vector2d ab = b - a;
      const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      const Eigen::Vector2d d = p - (a + t * ab);
      const double dist2 = d.squaredNorm();
      if (dist2 < best) {
        best = dist2;
        best_d = d;
        best_edge_normal = Eigen::Vector2d(ab.y(), -ab.x()).normalized();
      }
      if ((a.y() > p.y()) != (b.y() > p.y())) {
        const double x_cross = a.x() + (p.y() - a.y()) / (b.y() - a.y()) * (b.x() - a.x());
        if (p.x() < x_cross) inside = !inside;
      }
    }
    const double dist = std::sqrt(best);
    const double sign = inside ? -1.0 : 1.0;
    if (g) {
      Eigen::Vector2d u = dist > 1e-300 ? Eigen::Vector2d(best_d / dist * sign) : best_edge_normal;
      *g = Vec3(u.x(), u.y(), 0.0);
    }
    return sign * dist;
  };
}

// ---- combinations: right sign, 1-Lipschitz; see objects.h for exactness ----

SdfFunction unite(SdfFunction a, SdfFunction b) {
  return [=](const Vec3& p, Vec3* g) {
    Vec3 ga, gb;
    const double fa = a(p, g ? &ga : nullptr), fb = b(p, g ? &gb : nullptr);
    if (g) *g = fa <= fb ? ga : gb;
    return std::min(fa, fb);
  };
}

SdfFunction subtract(SdfFunction a, SdfFunction b) {  // a minus b: max(a, -b)
  return [=](const Vec3& p, Vec3* g) {
    Vec3 ga, gb;
    const double fa = a(p, g ? &ga : nullptr), fb = -b(p, g ? &gb : nullptr);
    if (g) *g = fa >= fb ? ga : Vec3(-gb);
    return std::max(fa, fb);
  };
}

// ---- outlines ----

// Polar curve r(theta) = r0 + sum of a few harmonics, sampled at n points.
std::vector<Eigen::Vector2d> loofa_outline(int n) {
  std::vector<Eigen::Vector2d> out;
  const Eigen::Vector2d c(12.5, 12.5);
  for (int i = 0; i < n; ++i) {
    const double th = 2.0 * kPi * i / n;
    const double r = 8.0 + 1.0 * std::cos(3.0 * th + 0.5) + 0.6 * std::sin(5.0 * th + 1.1) +
                     0.4 * std::cos(2.0 * th);
    out.emplace_back(c.x() + r * std::cos(th), c.y() + r * std::sin(th));
  }
  return out;
}

// Replaces each corner of a polygon by a circular fillet of the given radius,
// sampled with `per_corner` points (the arc is tangent to both edges).
std::vector<Eigen::Vector2d> fillet(const std::vector<Eigen::Vector2d>& corners, double radius,
                                    int per_corner) {
  std::vector<Eigen::Vector2d> out;
  const std::size_t n = corners.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d& V = corners[i];
    const Eigen::Vector2d u1 = (corners[(i + n - 1) % n] - V).normalized();
    const Eigen::Vector2d u2 = (corners[(i + 1) % n] - V).normalized();
    const double half = 0.5 * std::acos(std::clamp(u1.dot(u2), -1.0, 1.0));
    const double tangent = radius / std::tan(half);
    const Eigen::Vector2d C = V + (u1 + u2).normalized() * (radius / std::sin(half));
    const Eigen::Vector2d T1 = V + tangent * u1, T2 = V + tangent * u2;
    const double a1 = std::atan2(T1.y() - C.y(), T1.x() - C.x());
    double delta = std::atan2(T2.y() - C.y(), T2.x() - C.x()) - a1;
    while (delta > kPi) delta -= 2.0 * kPi;
    while (delta < -kPi) delta += 2.0 * kPi;
    for (int k = 0; k <= per_corner; ++k) {
      const double a = a1 + delta * k / per_corner;
      out.emplace_back(C.x() + radius * std::cos(a), C.y() + radius * std::sin(a));
    }
  }
  return out;
}

Eigen::VectorXd vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v(i++) = x;
  return v;
}

std::vector<Shape> make_shapes() {
  std::vector<Shape> shapes;
  const Eigen::VectorXd lo2 = vec({1.0, 1.0}), hi2 = vec({25.0, 25.0});
  const Eigen::VectorXd lo3 = vec({0.0, 0.0, 0.0}), hi3 = vec({1.0, 1.0, 1.0});
  auto add2 = [&](std::string name, std::string description, Eigen::VectorXd center, bool exact,
                  SdfFunction f) {
    shapes.push_back({{std::move(name), 2, std::move(description), lo2, hi2, std::move(center), exact},
                      std::move(f)});
  };
  auto add3 = [&](std::string name, std::string description, Eigen::VectorXd center, bool exact,
                  SdfFunction f) {
    shapes.push_back({{std::move(name), 3, std::move(description), lo3, hi3, std::move(center), exact},
                      std::move(f)});
  };

  add2("circle", "disc of radius 7 centred at (13, 13) (exact SDF)", vec({13.0, 13.0}), true,
       ball(Vec3(13.0, 13.0, 0.0), 7.0));
  add2("marker", "long rounded bar (stadium): segment (6.5,11.8)-(19.5,13.6), radius 3.3 (exact SDF)",
       vec({13.0, 12.7}), true, capsule(Vec3(6.5, 11.8, 0.0), Vec3(19.5, 13.6, 0.0), 3.3));
  add2("tape", "roll of tape (annulus) centred at (13, 12.5), radii 3.5 and 8.5 (exact SDF)",
       vec({13.0, 12.5}), true, annulus(Vec3(13.0, 12.5, 0.0), 3.5, 8.5));
  add2("loofa",
       "irregular smooth blob: polar curve r = 8 + cos(3t+0.5) + 0.6 sin(5t+1.1) + 0.4 cos(2t) about "
       "(12.5, 12.5) (exact SDF of a 720-gon within 1e-3 of the curve)",
       vec({12.5, 12.5}), true, polygon(loofa_outline(720)));
  add2("stapler",
       "C-shaped stapler side view, 20 x 13, a base and an arm joined at the back, 3-unit notch "
       "(non-convex; exact SDF of a polygon with fillets of radius 0.8)",
       vec({13.0, 12.5}), true,
       polygon(fillet({{3.0, 6.0}, {23.0, 6.0}, {23.0, 10.0}, {10.0, 10.0}, {10.0, 13.0}, {22.0, 14.0},
                       {21.0, 19.0}, {3.0, 19.0}},
                      0.8, 24)));

  const Vec3 c3(0.5, 0.5, 0.5);
  add3("sphere", "sphere of radius 0.2 m centred at (0.5, 0.5, 0.5) (exact SDF)", vec({0.5, 0.5, 0.5}), true,
       ball(c3, 0.2));
  add3("box", "box 0.4 x 0.24 x 0.16 m centred at (0.5, 0.5, 0.5), axis-aligned (exact SDF)",
       vec({0.5, 0.5, 0.5}), true, box(c3, Vec3(0.2, 0.12, 0.08)));
  add3("cylinder", "cylinder of radius 0.12 m and height 0.36 m, axis z, centred at (0.5, 0.5, 0.5) (exact SDF)",
       vec({0.5, 0.5, 0.5}), true, cylinder_z(c3, 0.12, 0.18));
  {
    // Cup: outer cylinder (radius 0.12, z in [0.32, 0.68]) minus the cavity (radius 0.105,
    // z from 0.34 up past the rim), so the wall is 15 mm and the bottom 20 mm thick.
    const SdfFunction outer = cylinder_z(Vec3(0.5, 0.5, 0.5), 0.12, 0.18);
    const SdfFunction cavity = cylinder_z(Vec3(0.5, 0.5, 0.56), 0.105, 0.22);
    const SdfFunction cup = subtract(outer, cavity);
    // Handle: half a torus (ring in the xz-plane, centre on the outer wall) outside the cup.
    const SdfFunction handle = subtract(torus_y(Vec3(0.62, 0.5, 0.5), 0.08, 0.015), outer);
    add3("mug",
         "mug: open cup of radius 0.12 m, height 0.36 m, 15 mm wall, 20 mm bottom, and a torus handle "
         "on the +x side (min/max of exact SDFs: a 1-Lipschitz bound)",
         vec({0.55, 0.5, 0.5}), false, unite(cup, handle));
  }
  add3("dumbbell",
       "dumbbell: balls of radius 0.12 m at x = 0.28 and 0.72 joined by a bar of radius 0.04 m "
       "(non-convex; union of exact SDFs: exact outside, a bound inside)",
       vec({0.5, 0.5, 0.5}), false,
       unite(unite(ball(Vec3(0.28, 0.5, 0.5), 0.12), ball(Vec3(0.72, 0.5, 0.5), 0.12)),
             capsule(Vec3(0.28, 0.5, 0.5), Vec3(0.72, 0.5, 0.5), 0.04)));
  return shapes;
}

const std::vector<Shape>& all_shapes() {
  static const std::vector<Shape> shapes = make_shapes();
  return shapes;
}

}  // namespace

const Shape& shape(const std::string& name) {
  for (const Shape& s : all_shapes()) {
    if (s.info.name == name) return s;
  }
  std::string valid;
  for (const Shape& s : all_shapes()) valid += (valid.empty() ? "" : ", ") + s.info.name;
  throw usage_error("unknown object '" + name + "' (expected one of: " + valid + ")");
}

double sphere_trace(const Shape& s, const Vec3& origin, const Vec3& dir, double t_max, double eps, int max_steps) {
  double t = 0.0;
  for (int step = 0; step < max_steps; ++step) {
    const double f = s.sdf(origin + t * dir, nullptr);
    if (f < eps) {
      // Converged to within eps in f; at a grazing angle that is eps / |cos| along
      // the ray, so refine with a few Newton steps on t -> f(origin + t dir).
      for (int k = 0; k < 3; ++k) {
        Vec3 g;
        const double fk = s.sdf(origin + t * dir, &g);
        const double slope = g.dot(dir);
        if (slope > -1e-3) break;
        const double step_t = -fk / slope;
        if (std::abs(step_t) > 1e3 * eps) break;  // not in the linear regime: keep the traced t
        t += step_t;
      }
      return t;
    }
    t += f;
    if (t > t_max) break;
  }
  return std::numeric_limits<double>::infinity();
}

double workspace_extent(const ObjectInfo& info) { return (info.workspace_upper - info.workspace_lower).maxCoeff(); }

Eigen::VectorXd default_camera_position(const ObjectInfo& info, double back, double up) {
  const Eigen::VectorXd c = 0.5 * (info.workspace_lower + info.workspace_upper);
  const double extent = workspace_extent(info);
  Eigen::VectorXd p = c;
  p(1) = info.workspace_lower(1) - back * extent;
  if (info.dim == 3) p(2) = c(2) + up * extent;
  return p;
}

}  // namespace detail

const std::vector<ObjectInfo>& bundled_objects() {
  static const std::vector<ObjectInfo> infos = [] {
    std::vector<ObjectInfo> out;
    for (const auto& s : detail::all_shapes()) out.push_back(s.info);
    return out;
  }();
  return infos;
}

const ObjectInfo& find_object(const std::string& name) { return detail::shape(name).info; }

namespace {
const detail::Shape& checked_shape(const std::string& name, const Eigen::MatrixXd& points) {
  const detail::Shape& s = detail::shape(name);
  if (points.rows() != s.info.dim) {
    throw usage_error("object '" + name + "' is " + std::to_string(s.info.dim) + "-D but the points have " +
                      std::to_string(points.rows()) + " rows (expected a " + std::to_string(s.info.dim) +
                      " x n matrix)");
  }
  if (!points.allFinite()) throw input_error("signed_distance: a query point is not finite");
  return s;
}
}  // namespace

Eigen::VectorXd signed_distance(const std::string& name, const Eigen::MatrixXd& points) {
  const detail::Shape& s = checked_shape(name, points);
  Eigen::VectorXd f(points.cols());
  for (Eigen::Index j = 0; j < points.cols(); ++j) f(j) = s.sdf(detail::lift(points, j), nullptr);
  return f;
}

Eigen::MatrixXd sdf_gradient(const std::string& name, const Eigen::MatrixXd& points) {
  const detail::Shape& s = checked_shape(name, points);
  Eigen::MatrixXd g(points.rows(), points.cols());
  detail::Vec3 gj;
  for (Eigen::Index j = 0; j < points.cols(); ++j) {
    s.sdf(detail::lift(points, j), &gj);
    g.col(j) = gj.head(points.rows());
  }
  return g;
}

}  // namespace gpis::inputs
