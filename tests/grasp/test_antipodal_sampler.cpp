// Antipodal parallel-jaw candidates on the GPIS mean (antipodal_sampler.h), on small 3-D GP
// fits of exact signed distances with fixed hyperparameters (no optimiser: fast).
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "gpis/grasp/antipodal_sampler.h"
#include "grasp/solid_gp.h"

using namespace gpis;
using namespace gpis::grasp;

using solidgp::box_half;
using solidgp::box_sdf;
using solidgp::cube;
using solidgp::fit_sdf;
using solidgp::sphere_points;
using solidgp::sphere_sdf;

TEST_CASE("antipodal sampler: on a sphere the pairs pass through the centre within the cone",
          "[grasp][antipodal]") {
  static const auto g = fit_sdf(sphere_sdf, 11);  // once for every section
  AntipodalOptions o;
  o.count = 40;
  o.max_width = 3.0;
  o.friction = 0.5;
  o.seed = 5;
  const auto r = antipodal_jaw_candidates(g, cube(), sphere_points(1.0, 400), o);
  REQUIRE(r.candidates.size() == 40);
  REQUIRE(r.pairs.size() == 40);
  // A chord of the unit sphere whose direction makes angle alpha with the inward normal at p1
  // passes the centre at distance sin(alpha) <= sin(atan tau) = tau / sqrt(1 + tau^2).
  const double cone = o.friction / std::sqrt(1.0 + o.friction * o.friction);
  for (std::size_t c = 0; c < r.pairs.size(); ++c) {
    const auto& p = r.pairs[c];
    INFO("candidate " << c);
    CHECK(std::abs(p.p1.norm() - 1.0) < 0.02);  // the mean's surface: the fit's error
    CHECK(std::abs(p.p2.norm() - 1.0) < 0.02);
    const double miss = (p.p1 - p.p1.dot(p.axis) * p.axis).norm();  // distance of the axis line from 0
    CHECK(miss <= cone + 0.02);
    CHECK(p.axis.dot(-p.n1) >= 1.0 / std::sqrt(1.0 + o.friction * o.friction) - 1e-12);
    CHECK(p.axis.dot(p.n2) >= 1.0 / std::sqrt(1.0 + o.friction * o.friction) - 1e-12);
    const auto& spec = r.candidates[c];
    REQUIRE(spec.jaw);
    CHECK(spec.jaw->width == o.max_width);
    CHECK((spec.jaw->center - 0.5 * (p.p1 + p.p2)).norm() < 1e-12);
    REQUIRE(spec.lines.size() == 2);
    CHECK(spec.lines[0].direction.normalized().isApprox(p.axis));
  }
  SECTION("deterministic for a seed") {
    const auto again = antipodal_jaw_candidates(g, cube(), sphere_points(1.0, 400), o);
    REQUIRE(again.pairs.size() == r.pairs.size());
    for (std::size_t c = 0; c < r.pairs.size(); ++c) {
      CHECK(again.pairs[c].p1 == r.pairs[c].p1);
      CHECK(again.pairs[c].p2 == r.pairs[c].p2);
      CHECK(again.candidates[c].jaw->approach == r.candidates[c].jaw->approach);
    }
    o.seed = 6;
    const auto other = antipodal_jaw_candidates(g, cube(), sphere_points(1.0, 400), o);
    CHECK(other.pairs.front().p1 != r.pairs.front().p1);
  }
  SECTION("a jaw narrower than the object everywhere: no candidates, not an error") {
    o.max_width = 1.5;  // every chord within the cone is >= 2 cos(atan 0.5) = 1.79 long
    o.max_attempts = 300;
    const auto none = antipodal_jaw_candidates(g, cube(), sphere_points(1.0, 400), o);
    CHECK(none.candidates.empty());
    CHECK(none.attempts == 300);
    CHECK(none.too_wide + none.no_crossing == none.attempts);
  }
  SECTION("bad options are usage errors") {
    o.max_width = 0.0;
    CHECK_THROWS_AS(antipodal_jaw_candidates(g, cube(), sphere_points(1.0, 10), o), Error);
    o.max_width = 1.0;
    o.torsion = -1.0;
    CHECK_THROWS_AS(antipodal_jaw_candidates(g, cube(), sphere_points(1.0, 10), o), Error);
  }
}

TEST_CASE("antipodal sampler: on a box the pairs lie on opposite faces", "[grasp][antipodal]") {
  const auto g = fit_sdf(box_sdf, 13);
  // Surface points on the true faces (a 12 x 12 grid on each of the six faces).
  std::vector<Eigen::Vector3d> pts;
  for (int axis = 0; axis < 3; ++axis)
    for (const double side : {-1.0, 1.0})
      for (int a = 0; a < 12; ++a)
        for (int b = 0; b < 12; ++b) {
          Eigen::Vector3d x;
          const int u = (axis + 1) % 3, v = (axis + 2) % 3;
          x[axis] = side * box_half()[axis];
          x[u] = box_half()[u] * (-0.9 + 1.8 * a / 11.0);
          x[v] = box_half()[v] * (-0.9 + 1.8 * b / 11.0);
          pts.push_back(x);
        }
  Eigen::MatrixXd surface(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) surface.col(static_cast<Eigen::Index>(i)) = pts[i];
  AntipodalOptions o;
  o.count = 40;
  o.max_width = 3.0;
  o.friction = 0.3;
  o.seed = 2;
  const auto r = antipodal_jaw_candidates(g, cube(), surface, o);
  REQUIRE(r.candidates.size() == 40);
  int per_axis[3] = {0, 0, 0};
  for (std::size_t c = 0; c < r.pairs.size(); ++c) {
    const auto& p = r.pairs[c];
    // The face of a point: the axis where it is closest to the face plane |x_i| = h_i.
    auto face = [](const Eigen::Vector3d& x) {
      Eigen::Index axis = 0;
      (x.cwiseAbs() - box_half()).cwiseAbs().minCoeff(&axis);
      return axis;
    };
    const Eigen::Index a1 = face(p.p1), a2 = face(p.p2);
    INFO("candidate " << c << " p1 " << p.p1.transpose() << " p2 " << p.p2.transpose());
    CHECK(a1 == a2);
    CHECK(p.p1[a1] * p.p2[a1] < 0.0);  // opposite sides
    // On the face planes up to the fit's error: the SE mean rounds the box's edges, by up to
    // 0.06 near an edge at this resolution (grid spacing 0.33, length 0.8; measured 0.059).
    CHECK(std::abs(std::abs(p.p1[a1]) - box_half()[a1]) < 0.1);
    CHECK(std::abs(std::abs(p.p2[a2]) - box_half()[a2]) < 0.1);
    ++per_axis[a1];
  }
  // Every pair of faces is sampled (draws are uniform over the face points).
  CHECK(per_axis[0] > 0);
  CHECK(per_axis[1] > 0);
  CHECK(per_axis[2] > 0);
}
