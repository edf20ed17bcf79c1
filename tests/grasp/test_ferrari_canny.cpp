// Ferrari–Canny quality Q_l^- and the exact circular-cone quality q (eqs. 15–21).
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "gpis/grasp/expanding_polytope.h"
#include "gpis/grasp/ferrari_canny.h"
#include "grasp/grasp_fixtures.h"

using gpis::grasp::exact_quality;
using gpis::grasp::ExactQualityOptions;
using gpis::grasp::ferrari_canny;
using gpis::grasp::FerrariCannyOptions;
using gpis::grasp::Grasp;
using gpis::grasp::HullMethod;

using grasp_fixtures::antipodal_box;
using grasp_fixtures::random_grasp;
using grasp_fixtures::random_unit;
using grasp_fixtures::vec;

TEST_CASE("2-D antipodal box grasp has the hand-computed quality", "[grasp][ferrari_canny]") {
  // Contacts c = (∓a, 0), inward normals ±x, z = 0, friction mu. The four primitive wrenches
  // (fx, fy, r_x fy − r_y fx) are A = (1, mu, −a mu), B = (1, −mu, a mu) (left contact) and
  // C = (−1, mu, a mu), D = (−1, −mu, −a mu) (right contact). Their centroid is the origin, and
  // the symmetries (x,y,t) -> (x,−y,−t) and (−x,y,−t) permute them transitively, so all four
  // faces of the tetrahedron are at the same distance. Face ABC: (B−A) × (C−A) =
  // (0,−2mu,2a mu) × (−2,0,2a mu) = −4mu (a mu, a, 1), plane <(a mu, a, 1), x> = a mu through A
  // (D gives −3a mu, on the origin's side). So Q = a mu / sqrt(a² mu² + a² + 1); for the
  // unit-width box (a = 1/2) Q = mu / sqrt(mu² + 5).
  for (double a : {0.5, 0.25, 2.0}) {
    for (double mu : {1e-6, 0.1, 0.5, 1.0, 3.0}) {
      const double expected = a * mu / std::sqrt(a * a * mu * mu + a * a + 1.0);
      const Grasp g = antipodal_box(a, mu);
      for (HullMethod method : {HullMethod::Enumerate, HullMethod::Qhull}) {
        FerrariCannyOptions options;
        options.hull_method = method;
        const auto q = ferrari_canny(g, options);
        CHECK(q.quality == Approx(expected).epsilon(1e-12));
        CHECK(q.force_closure);
        CHECK(q.status == "force_closure");
      }
      // The exact quality (support-function minimisation) agrees: in 2-D the cone is exact.
      const auto exact = exact_quality(g);
      CHECK(exact.quality == Approx(expected).epsilon(1e-8));
    }
  }
  SECTION("torque scaling s replaces a by s a in the torque coordinate") {
    const double a = 0.5, mu = 0.4, s = 3.0;
    FerrariCannyOptions options;
    options.torque_scale = s;
    const double expected = s * a * mu / std::sqrt(s * s * a * a * mu * mu + s * s * a * a + 1.0);
    CHECK(ferrari_canny(antipodal_box(a, mu), options).quality == Approx(expected).epsilon(1e-12));
  }
}

TEST_CASE("Grasps known not to be in force closure give quality <= 0", "[grasp][ferrari_canny]") {
  SECTION("two contacts pushing the same way (all normals parallel): degenerate, Q = -1") {
    // Every primitive force has f_x = <f, n> = 1, so the wrenches lie in the plane f_x = 1
    // (a flat hull) at distance >= 1; the mean of the left contact's two edges, (1, 0, 0),
    // is at distance exactly 1. So Q = -1.
    Grasp g = antipodal_box(0.5, 0.5);
    g.normals[1] = vec({1.0, 0.0});
    const auto q = ferrari_canny(g);
    CHECK(q.quality == Approx(-1.0).epsilon(1e-12));
    CHECK_FALSE(q.force_closure);
    CHECK(q.status == "degenerate");
    FerrariCannyOptions qhull;
    qhull.hull_method = HullMethod::Qhull;
    CHECK(ferrari_canny(g, qhull).quality == Approx(-1.0).epsilon(1e-12));
    CHECK(exact_quality(g).quality == Approx(-1.0).epsilon(1e-8));
  }
  SECTION("3-D: all normals parallel with contacts symmetric about z: degenerate, Q = -1") {
    // <f, n> = 1 for every primitive force; averaging all edges of both contacts gives
    // (n, ((r_1 + r_2)/2) × n) = (n, 0), at distance 1.
    Grasp g;
    g.dim = 3;
    g.contacts = {vec({0.0, -0.5, 0.0}), vec({0.0, 0.5, 0.0}), vec({0.0, 0.0, 0.3}),
                  vec({0.0, 0.0, -0.3})};
    g.normals.assign(4, vec({1.0, 0.0, 0.0}));
    g.center_of_mass = vec({0.0, 0.0, 0.0});
    g.friction = 0.7;
    const auto q = ferrari_canny(g);
    CHECK(q.quality == Approx(-1.0).epsilon(1e-10));
    CHECK_FALSE(q.force_closure);
    CHECK(q.status == "degenerate");
  }
  SECTION("contacts whose cones all point upwards: the origin is outside the hull") {
    // Normals (±cos 60°, sin 60°) with friction 0.5 < tan 60°: every force has f_y > 0.
    Grasp g = antipodal_box(0.5, 0.5);
    g.normals = {vec({0.5, std::sqrt(0.75)}), vec({-0.5, std::sqrt(0.75)})};
    const auto q = ferrari_canny(g);
    CHECK(q.quality < 0.0);
    CHECK_FALSE(q.force_closure);
    CHECK(q.status == "not_force_closure");
    // -d(0, W) equals min_u h(u) (eq. 16 outside the hull), computed independently.
    CHECK(exact_quality(g).quality == Approx(q.quality).epsilon(1e-8));
  }
}

TEST_CASE("Enumerated 3-D hull equals Qhull on random 2-D grasps", "[grasp][ferrari_canny]") {
  std::mt19937_64 rng(20240601);
  FerrariCannyOptions enumerate, qhull;
  enumerate.hull_method = HullMethod::Enumerate;
  qhull.hull_method = HullMethod::Qhull;
  int closure = 0, total = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Grasp g = random_grasp(rng, 2, 2 + trial % 4, 1.2);
    const auto a = ferrari_canny(g, enumerate);
    const auto b = ferrari_canny(g, qhull);
    INFO("trial " << trial);
    REQUIRE(std::isfinite(a.quality));
    CHECK(a.quality == Approx(b.quality).epsilon(1e-9).margin(1e-12));
    CHECK(a.force_closure == b.force_closure);
    closure += a.force_closure ? 1 : 0;
    ++total;
  }
  // The sample must exercise both branches.
  CHECK(closure > total / 10);
  CHECK(closure < total - total / 10);
}

TEST_CASE("2-D Q_l^- equals the exact support-function quality", "[grasp][ferrari_canny][heavy]") {
  std::mt19937_64 rng(7);
  int closure = 0;
  for (int trial = 0; trial < 150; ++trial) {
    const Grasp g = random_grasp(rng, 2, 2 + trial % 3, 0.8);
    const auto polytope = ferrari_canny(g);
    ExactQualityOptions options;
    options.seed = static_cast<unsigned long long>(trial) + 1;
    const auto exact = exact_quality(g, options);
    INFO("trial " << trial << " status " << polytope.status);
    CHECK(exact.quality == Approx(polytope.quality).epsilon(1e-7).margin(1e-9));
    CHECK(exact.force_closure == polytope.force_closure);
    closure += polytope.force_closure ? 1 : 0;
  }
  CHECK(closure > 30);
}

namespace {

// Theorem 1 on random 3-D force-closure grasps with three contacts. The l-edge cones (edges
// at 2πj/l from the same tangent) are nested for l = 4, 8, 16, ..., so Q_l^- is
// non-decreasing in l; the inscribed cone lies inside the circular one, so Q_l^- <= q; the
// circumscribed cone (the same edges with friction tau / cos(π/l)) contains it, so
// q <= Q_l^-(tau / cos(π/l)). The sandwich closes as l grows, which also checks that the
// exact minimiser finds the global minimum of eq. 21 (any direction only gives an upper bound).
void check_theorem_1(const std::vector<int>& edges, int grasps) {
  std::mt19937_64 rng(99);
  int tested = 0;
  for (int trial = 0; tested < grasps && trial < 200; ++trial) {
    const Grasp g = random_grasp(rng, 3, 3, 0.4);
    if (!ferrari_canny(g).force_closure) continue;
    ++tested;
    const double exact = exact_quality(g).quality;
    double previous = -1e300, previous_width = 1e300;
    for (int l : edges) {
      FerrariCannyOptions options;
      options.cone_edges = l;
      const double inner = ferrari_canny(g, options).quality;
      Grasp wider = g;
      wider.friction = g.friction / std::cos(3.14159265358979323846 / l);
      const double outer = ferrari_canny(wider, options).quality;
      INFO("trial " << trial << " l " << l << " inner " << inner << " exact " << exact
                    << " outer " << outer);
      CHECK(inner >= previous - 1e-12);
      CHECK(inner <= exact + 1e-10);
      CHECK(exact <= outer + 1e-10);
      CHECK(outer - inner <= previous_width + 1e-10);
      previous = inner;
      previous_width = outer - inner;
    }
    // The sandwich at the finest l pins q to within a few per cent (measured widths are
    // <= 1e-2 q at l = 32): a looser check that Q_l^- -> q.
    CHECK(previous_width <= 0.05 * exact);
  }
  CHECK(tested == grasps);
}

}  // namespace

TEST_CASE("3-D Q_l^- rises towards the exact Q and never exceeds it (Theorem 1)",
          "[grasp][ferrari_canny]") {
  check_theorem_1({4, 8, 16, 32}, 5);
}

TEST_CASE("3-D Theorem 1 up to l = 64", "[grasp][ferrari_canny][slow]") {
  check_theorem_1({4, 8, 16, 32, 64}, 5);
}

TEST_CASE("Distance to a hull: Wolfe's algorithm on hand cases", "[grasp][ferrari_canny]") {
  Eigen::MatrixXd p(2, 2);
  p << 1, 0, 0, 1;  // segment from (1,0) to (0,1): closest point (1/2, 1/2)
  CHECK(gpis::grasp::distance_to_hull(p) == Approx(std::sqrt(0.5)).epsilon(1e-14));
  Eigen::MatrixXd square(2, 4);
  square << -1, 1, 1, -1, -1, -1, 1, 1;  // contains the origin
  CHECK(gpis::grasp::distance_to_hull(square) == 0.0);
  Eigen::MatrixXd shifted = square;
  shifted.row(0).array() += 3.0;  // [2,4] x [-1,1]: closest point (2, 0)
  CHECK(gpis::grasp::distance_to_hull(shifted) == Approx(2.0).epsilon(1e-14));
  Eigen::MatrixXd triangle(3, 3);  // triangle in the plane z = 1 containing (0,0,1)
  triangle << 1, -1, 0, 0, -1, 1, 1, 1, 1;
  CHECK(gpis::grasp::distance_to_hull(triangle) == Approx(1.0).epsilon(1e-14));
}

TEST_CASE("Invalid grasps are rejected with a clear error", "[grasp][ferrari_canny]") {
  using gpis::Error;
  using gpis::ErrorCategory;
  auto category_of = [](const Grasp& g, const FerrariCannyOptions& options = {}) {
    try {
      ferrari_canny(g, options);
    } catch (const Error& e) {
      return static_cast<int>(e.category());
    }
    return -1;
  };
  const int usage = static_cast<int>(ErrorCategory::Usage);
  const int input = static_cast<int>(ErrorCategory::Input);
  Grasp one = antipodal_box(0.5, 0.5);
  one.contacts.pop_back();
  one.normals.pop_back();
  CHECK(category_of(one) == usage);
  Grasp coincident = antipodal_box(0.5, 0.5);
  coincident.contacts[1] = coincident.contacts[0];
  CHECK(category_of(coincident) == input);
  Grasp frictionless = antipodal_box(0.5, 0.0);
  CHECK(category_of(frictionless) == usage);
  Grasp negative = antipodal_box(0.5, -0.1);
  CHECK(category_of(negative) == usage);
  Grasp zero_normal = antipodal_box(0.5, 0.5);
  zero_normal.normals[0].setZero();
  CHECK(category_of(zero_normal) == input);
  Grasp long_normal = antipodal_box(0.5, 0.5);
  long_normal.normals[0] *= 1.01;
  CHECK(category_of(long_normal) == input);
  Grasp nan_contact = antipodal_box(0.5, 0.5);
  nan_contact.contacts[0](1) = std::nan("");
  CHECK(category_of(nan_contact) == input);
  Grasp nan_friction = antipodal_box(0.5, std::nan(""));
  CHECK(category_of(nan_friction) == usage);
  Grasp wrong_size = antipodal_box(0.5, 0.5);
  wrong_size.center_of_mass = vec({0.0, 0.0, 0.0});
  CHECK(category_of(wrong_size) == usage);
  Grasp good = antipodal_box(0.5, 0.5);
  FerrariCannyOptions bad_scale;
  bad_scale.torque_scale = 0.0;
  CHECK(category_of(good, bad_scale) == usage);
  Grasp three_d;
  three_d.dim = 3;
  three_d.contacts = {vec({1, 0, 0}), vec({-1, 0, 0})};
  three_d.normals = {vec({-1, 0, 0}), vec({1, 0, 0})};
  three_d.center_of_mass = vec({0, 0, 0});
  FerrariCannyOptions two_edges;
  two_edges.cone_edges = 2;
  CHECK(category_of(three_d, two_edges) == usage);
  CHECK_THROWS_AS(gpis::grasp::wrench_set_quality(Eigen::MatrixXd(6, 0)), Error);
}

// --- Soft-finger contacts (grasp.h: torsion gamma about each normal) ------------------------

namespace {

// Two contacts on opposite faces x = ∓a of a box, inward normals ±x, z = 0, torsion gamma.
Grasp jaw_box(double a, double friction, double torsion) {
  Grasp g;
  g.dim = 3;
  g.contacts = {vec({-a, 0.0, 0.0}), vec({a, 0.0, 0.0})};
  g.normals = {vec({1.0, 0.0, 0.0}), vec({-1.0, 0.0, 0.0})};
  g.center_of_mass = vec({0.0, 0.0, 0.0});
  g.friction = friction;
  g.torsion = torsion;
  return g;
}

// A roughly antipodal pair (a parallel-jaw grasp) on the unit sphere around a jittered z, with
// normals perturbed by `spread`, friction in [0.2, 1] and torsion in [0.01, 0.3].
Grasp random_jaw_grasp(std::mt19937_64& rng, double spread) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Grasp g = random_grasp(rng, 3, 2, spread);
  g.contacts[1] = (-g.contacts[0] + 0.2 * random_unit(rng, 3)).normalized();
  g.normals[1] = (-g.contacts[1] + spread * random_unit(rng, 3)).normalized();
  g.torsion = 0.01 + 0.29 * unit(rng);
  return g;
}

}  // namespace

TEST_CASE("Soft-finger primitive wrenches: 2l per contact, the torsion +-gamma n on each edge",
          "[grasp][ferrari_canny][soft_finger]") {
  const Grasp point = jaw_box(0.5, 0.5, 0.0), soft = jaw_box(0.5, 0.5, 0.2);
  const Eigen::MatrixXd wp = gpis::grasp::primitive_wrenches(point);
  const Eigen::MatrixXd ws = gpis::grasp::primitive_wrenches(soft);
  REQUIRE(wp.cols() == 16);
  REQUIRE(ws.cols() == 32);
  for (int i = 0; i < 2; ++i)
    for (int e = 0; e < 8; ++e) {
      const Eigen::VectorXd p = wp.col(8 * i + e);
      Eigen::VectorXd plus = p, minus = p;
      plus.tail<3>() += 0.2 * soft.normals[static_cast<std::size_t>(i)];
      minus.tail<3>() -= 0.2 * soft.normals[static_cast<std::size_t>(i)];
      CHECK((ws.col(16 * i + 2 * e) - plus).norm() < 1e-15);
      CHECK((ws.col(16 * i + 2 * e + 1) - minus).norm() < 1e-15);
    }
  Grasp planar = antipodal_box(0.5, 0.5);
  planar.torsion = 0.1;
  CHECK_THROWS_AS(ferrari_canny(planar), gpis::Error);
  Grasp negative = jaw_box(0.5, 0.5, -0.1);
  CHECK_THROWS_AS(ferrari_canny(negative), gpis::Error);
  CHECK(gpis::grasp::soft_finger_torsion(0.6, 0.01) == Approx(0.004).epsilon(1e-14));
  CHECK(gpis::grasp::contact_model_name(0.0) == "point");
  CHECK(gpis::grasp::contact_model_name(0.1) == "soft_finger");
}

TEST_CASE("Soft-finger Ferrari-Canny: the expanding polytope equals Qhull to 1e-10",
          "[grasp][ferrari_canny][soft_finger]") {
  std::mt19937_64 rng(1717);
  FerrariCannyOptions qhull;
  qhull.hull_method = HullMethod::Qhull;
  int closure = 0, total = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Grasp g;
    if (trial % 2 == 0) {
      g = random_jaw_grasp(rng, 0.3);  // parallel-jaw grasps (2 contacts)
    } else {
      g = random_grasp(rng, 3, 2 + trial % 3, 0.5);  // random soft-finger sets, 2..4 contacts
      g.torsion = 0.3 * std::uniform_real_distribution<double>(0.0, 1.0)(rng);
    }
    const auto a = ferrari_canny(g);
    const auto b = ferrari_canny(g, qhull);
    INFO("trial " << trial << " " << a.status << " " << a.quality << " vs " << b.quality);
    REQUIRE(std::isfinite(a.quality));
    CHECK(a.force_closure == b.force_closure);
    CHECK(std::abs(a.quality - b.quality) <= 1e-10 * std::max(std::abs(b.quality), 1e-3));
    closure += a.force_closure ? 1 : 0;
    ++total;
  }
  CHECK(closure > total / 10);
  CHECK(closure < total - total / 10);
}

TEST_CASE("Parallel jaw on opposite box faces: force closure with torsion only, closed form",
          "[grasp][ferrari_canny][soft_finger]") {
  // Contacts (∓a, 0, 0), inward normals ±x, z = 0, friction tau, l = 8, torsion gamma. Each
  // primitive wrench is (s, p, q, t, a s q, −a s p) with s = ±1 (the contact), (p, q) a vertex of
  // the friction octagon P (circumradius tau; the same octagon at both contacts) and t = ±gamma
  // chosen independently. So W = A × [−gamma, gamma] with A = conv{(s, y, a s R y)} ⊂ R^5
  // (R the −90° rotation), and the distance from the origin to the boundary of a product is
  // Q = min(gamma, Q_A).
  //   gamma = 0: W is flat (no torque about the axis): not in force closure.
  //   Q_A: h_A(u0, v, w) = max(u0 + h_P(v + aR^T w), −u0 + h_P(v − aR^T w)) >= max(|u0|,
  //   kappa |v|, kappa a |w|) with kappa = tau cos(π/8) (h_P >= kappa |.|, P symmetric, h_P
  //   sublinear), so on the unit sphere Q_A >= m = (1 + kappa^−2 + (kappa a)^−2)^(−1/2).
  //   The bound is attained: take v along an edge normal of P (h_P(v) = kappa |v|), |v| = m/kappa,
  //   a R^T w = −v (|w| = m/(kappa a)) and u0 = m; then h_A = max(m + h_P(0), −m + h_P(2v)) = m.
  //   So Q = min(gamma, m) exactly; for the circular cone (eqs. 19-21) kappa = tau.
  const double a = 0.5, tau = 0.5;
  const double kappa = tau * std::cos(3.14159265358979323846 / 8.0);
  const double m = 1.0 / std::sqrt(1.0 + 1.0 / (kappa * kappa) + 1.0 / (kappa * a * kappa * a));
  REQUIRE(m > 0.2);  // 0.2023
  FerrariCannyOptions qhull;
  qhull.hull_method = HullMethod::Qhull;

  const auto point = ferrari_canny(jaw_box(a, tau, 0.0));
  CHECK_FALSE(point.force_closure);
  CHECK(point.status == "degenerate");
  CHECK_FALSE(ferrari_canny(jaw_box(a, tau, 0.0), qhull).force_closure);

  for (double gamma : {1e-3, 0.05, 0.1, 0.2}) {
    INFO("gamma " << gamma);
    const auto q = ferrari_canny(jaw_box(a, tau, gamma));
    CHECK(q.force_closure);
    CHECK(q.quality == Approx(gamma).epsilon(1e-12));
    CHECK(ferrari_canny(jaw_box(a, tau, gamma), qhull).quality == Approx(gamma).epsilon(1e-12));
    // The circular cone (eqs. 19-21 with the torsion term): the same argument with kappa = tau.
    CHECK(exact_quality(jaw_box(a, tau, gamma)).quality == Approx(gamma).epsilon(1e-7));
  }
  // Large gamma: Q = Q_A = m; Q_A also computed independently as the 5-D quality of the
  // point-contact wrenches without their (zero) torque-about-x row.
  const Eigen::MatrixXd wp = gpis::grasp::primitive_wrenches(jaw_box(a, tau, 0.0));
  REQUIRE(wp.row(3).cwiseAbs().maxCoeff() < 1e-15);
  Eigen::MatrixXd w5(5, wp.cols());
  w5 << wp.topRows(3), wp.bottomRows(2);
  const auto qa = gpis::grasp::wrench_set_quality(w5, HullMethod::Qhull);
  REQUIRE(qa.force_closure);
  CHECK(qa.quality == Approx(m).epsilon(1e-12));
  for (double gamma : {0.25, 2.0}) {
    INFO("gamma " << gamma);
    const auto big = ferrari_canny(jaw_box(a, tau, gamma));
    CHECK(big.force_closure);
    CHECK(big.quality == Approx(m).epsilon(1e-12));
    CHECK(ferrari_canny(jaw_box(a, tau, gamma), qhull).quality == Approx(m).epsilon(1e-12));
  }
  const double m_circular = 1.0 / std::sqrt(1.0 + 1.0 / (tau * tau) + 1.0 / (tau * a * tau * a));
  CHECK(exact_quality(jaw_box(a, tau, 2.0)).quality == Approx(m_circular).epsilon(1e-7));
}

// --- The embedding calls: the tangent frame and the edge normalisation (issue 19) ------------

TEST_CASE("tangent_frame: a right-handed orthonormal frame, the one the cone edges use",
          "[grasp][ferrari_canny]") {
  std::mt19937_64 rng(19);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d n = random_unit(rng, 3);
    const auto frame = gpis::grasp::tangent_frame(n);
    CHECK(std::abs(frame.t1.norm() - 1.0) < 1e-15);
    CHECK(std::abs(frame.t2.norm() - 1.0) < 1e-15);
    CHECK(std::abs(frame.t1.dot(n)) < 1e-15);
    CHECK(std::abs(frame.t2.dot(n)) < 1e-15);
    CHECK(std::abs(frame.t1.dot(frame.t2)) < 1e-15);
    CHECK((frame.t1.cross(frame.t2) - n).norm() < 1e-15);  // right-handed: t1 x t2 = n
  }
  // Edge j of a point contact is n + tau (cos th_j t1 + sin th_j t2), th_j = 2 pi j / l.
  std::mt19937_64 grasp_rng(7);
  const Grasp g = random_grasp(grasp_rng, 3, 3, 0.3);
  FerrariCannyOptions o;
  o.cone_edges = 6;
  const Eigen::MatrixXd w = gpis::grasp::primitive_wrenches(g, o);
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d n = g.normals[static_cast<std::size_t>(i)];
    const auto frame = gpis::grasp::tangent_frame(n);
    for (int e = 0; e < 6; ++e) {
      const double th = 2.0 * 3.14159265358979323846 * e / 6;
      const Eigen::Vector3d f = n + g.friction * (std::cos(th) * frame.t1 + std::sin(th) * frame.t2);
      CHECK((w.col(6 * i + e).head<3>() - f).norm() < 1e-15);
    }
  }
}

TEST_CASE("Unit cone edges: every wrench and the quality divide by sqrt(1 + tau^2)",
          "[grasp][ferrari_canny]") {
  std::mt19937_64 rng(23);
  FerrariCannyOptions unit;
  unit.edges = gpis::grasp::EdgeNormalisation::UnitEdge;
  int closed = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int dim = trial % 2 == 0 ? 2 : 3;
    Grasp g = trial % 4 == 3 ? random_jaw_grasp(rng, 0.2) : random_grasp(rng, dim, dim == 2 ? 3 : 4, 0.4);
    const double k = std::sqrt(1.0 + g.friction * g.friction);
    const Eigen::MatrixXd plain = gpis::grasp::primitive_wrenches(g), unit_w = gpis::grasp::primitive_wrenches(g, unit);
    REQUIRE(plain.cols() == unit_w.cols());
    CHECK((unit_w * k - plain).norm() <= 1e-14 * plain.norm());
    const Eigen::Index fdim = g.dim;  // the force block of each wrench is a unit vector
    for (Eigen::Index c = 0; c < unit_w.cols(); ++c) CHECK(std::abs(unit_w.col(c).head(fdim).norm() - 1.0) < 1e-14);
    const auto q = ferrari_canny(g), qu = ferrari_canny(g, unit);
    CHECK(q.status == qu.status);
    CHECK(std::abs(qu.quality * k - q.quality) <= 1e-12 * std::max(1.0, std::abs(q.quality)));
    closed += q.force_closure ? 1 : 0;
  }
  CHECK(closed >= 5);  // the comparison covers force-closure grasps, not only negative distances
}

TEST_CASE("The expanding polytope takes the caller's scale: the same result as its own",
          "[grasp][ferrari_canny]") {
  std::mt19937_64 rng(31);
  for (int trial = 0; trial < 20; ++trial) {
    const Grasp g = random_grasp(rng, 3, 4, 0.3);
    const Eigen::MatrixXd w = gpis::grasp::primitive_wrenches(g);
    const double scale = w.colwise().norm().maxCoeff();
    const auto own = gpis::grasp::expanding_polytope_min_offset(w);
    const auto given = gpis::grasp::expanding_polytope_min_offset(w, scale);
    REQUIRE(own.has_value() == given.has_value());
    if (own) {
      CHECK(own->min_offset == given->min_offset);
      CHECK(own->points_added == given->points_added);
    }
  }
  CHECK_FALSE(gpis::grasp::expanding_polytope_min_offset(Eigen::MatrixXd::Identity(3, 4), -1.0).has_value());
}
