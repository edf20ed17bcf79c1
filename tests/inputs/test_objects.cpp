// Bundled objects: signed distances against closed forms, gradients against
// finite differences, and the eikonal / closest-point properties of exact SDFs.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "gpis/error.h"
#include "gpis/inputs/objects.h"

using gpis::inputs::bundled_objects;
using gpis::inputs::find_object;
using gpis::inputs::sdf_gradient;
using gpis::inputs::signed_distance;

namespace {

constexpr double kPi = 3.14159265358979323846;

double sdf_at(const std::string& name, const Eigen::VectorXd& p) { return signed_distance(name, p)(0); }

Eigen::VectorXd v2(double x, double y) { return Eigen::Vector2d(x, y); }
Eigen::VectorXd v3(double x, double y, double z) { return Eigen::Vector3d(x, y, z); }

// Uniform random points in the object's workspace, fixed seed.
Eigen::MatrixXd random_points(const gpis::inputs::ObjectInfo& info, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixXd P(info.dim, n);
  for (int j = 0; j < n; ++j) {
    for (int d = 0; d < info.dim; ++d) {
      P(d, j) = info.workspace_lower(d) + u(rng) * (info.workspace_upper(d) - info.workspace_lower(d));
    }
  }
  return P;
}

}  // namespace

TEST_CASE("bundled objects are listed and looked up", "[objects]") {
  const auto& all = bundled_objects();
  int n2 = 0, n3 = 0;
  for (const auto& o : all) {
    (o.dim == 2 ? n2 : n3)++;
    CHECK(o.workspace_lower.size() == o.dim);
    CHECK(o.center.size() == o.dim);
    CHECK(find_object(o.name).name == o.name);
    CHECK(!o.description.empty());
  }
  CHECK(n2 >= 4);
  CHECK(n3 >= 4);
  for (const char* name : {"marker", "tape", "loofa", "stapler", "box", "cylinder", "mug", "dumbbell"}) {
    CHECK_NOTHROW(find_object(name));
  }
  try {
    find_object("teapot");
    FAIL("expected an error");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Usage);
    CHECK_THAT(e.what(), Catch::Contains("teapot") && Catch::Contains("marker") && Catch::Contains("mug"));
  }
  CHECK_THROWS_AS(signed_distance("marker", Eigen::MatrixXd::Zero(3, 2)), gpis::Error);
}

TEST_CASE("2-D objects match closed forms", "[objects]") {
  // marker: stadium around segment a-b radius 3.3; perpendicular through the midpoint.
  const Eigen::Vector2d a(6.5, 11.8), b(19.5, 13.6), mid = 0.5 * (a + b);
  const Eigen::Vector2d along = (b - a).normalized(), perp(-along.y(), along.x());
  for (double s : {-6.0, -3.3, -1.0, 0.0, 2.0, 3.3, 7.5}) {
    CHECK(sdf_at("marker", mid + s * perp) == Approx(std::abs(s) - 3.3).margin(1e-12));
  }
  // end cap: circle of radius 3.3 around b, beyond the end
  for (double ang : {-1.2, 0.0, 0.7}) {
    const Eigen::Vector2d dir = std::cos(ang) * along + std::sin(ang) * perp;
    CHECK(sdf_at("marker", b + 5.0 * dir) == Approx(5.0 - 3.3).margin(1e-12));
  }
  // tape: annulus radii 3.5 and 8.5 about (13, 12.5): f = max(r - 8.5, 3.5 - r).
  for (double r : {0.0, 1.0, 3.5, 5.0, 6.0, 8.5, 10.0}) {
    for (double ang : {0.3, 2.0, 4.4}) {
      const Eigen::Vector2d p(13.0 + r * std::cos(ang), 12.5 + r * std::sin(ang));
      CHECK(sdf_at("tape", p) == Approx(std::max(r - 8.5, 3.5 - r)).margin(1e-12));
    }
  }
  // circle of radius 7 at (13, 13)
  CHECK(sdf_at("circle", v2(13.0, 13.0)) == Approx(-7.0));
  CHECK(sdf_at("circle", v2(13.0, 24.0)) == Approx(4.0));
  // stapler: edges y = 6 and y = 10 of the base, notch between y = 10 and the arm.
  CHECK(sdf_at("stapler", v2(15.0, 8.0)) == Approx(-2.0).margin(1e-12));     // mid-base: 2 from both edges
  CHECK(sdf_at("stapler", v2(15.0, 11.5)) == Approx(1.5).margin(1e-12));     // in the notch: 1.5 above the base
  CHECK(sdf_at("stapler", v2(15.0, 3.0)) == Approx(3.0).margin(1e-12));      // below the base
  CHECK(sdf_at("stapler", v2(6.0, 12.0)) < 0.0);                             // the back joins base and arm
  // loofa: its smooth polar curve lies within the documented 1e-3 of the zero level set.
  for (int i = 0; i < 1000; ++i) {
    const double th = 2.0 * kPi * (i + 0.37) / 1000.0;
    const double r = 8.0 + std::cos(3.0 * th + 0.5) + 0.6 * std::sin(5.0 * th + 1.1) + 0.4 * std::cos(2.0 * th);
    const Eigen::Vector2d p(12.5 + r * std::cos(th), 12.5 + r * std::sin(th));
    REQUIRE(std::abs(sdf_at("loofa", p)) < 1e-3);
    // 0.5 further out along the ray from the centre is outside, 0.5 in is inside
    const Eigen::Vector2d u(std::cos(th), std::sin(th));
    REQUIRE(sdf_at("loofa", p + 0.5 * u) > 0.0);
    REQUIRE(sdf_at("loofa", p - 0.5 * u) < 0.0);
  }
  CHECK(sdf_at("loofa", v2(12.5, 12.5)) < -5.0);  // r >= 8 - 2 = 6 everywhere
  CHECK(sdf_at("loofa", v2(12.5, 12.5)) > -8.0);
}

TEST_CASE("3-D objects match closed forms", "[objects]") {
  // box: half extents (0.2, 0.12, 0.08) about (0.5, 0.5, 0.5)
  CHECK(sdf_at("box", v3(0.5, 0.5, 0.5)) == Approx(-0.08));
  CHECK(sdf_at("box", v3(0.5, 0.5, 0.7)) == Approx(0.12));
  const Eigen::Vector3d corner(0.7, 0.62, 0.58);
  const Eigen::Vector3d off(0.03, 0.04, 0.12);
  CHECK(sdf_at("box", corner + off) == Approx(off.norm()));
  CHECK(sdf_at("box", corner) == Approx(0.0).margin(1e-15));
  // cylinder: radius 0.12, half height 0.18, axis z
  CHECK(sdf_at("cylinder", v3(0.5, 0.5, 0.5)) == Approx(-0.12));
  CHECK(sdf_at("cylinder", v3(0.8, 0.5, 0.5)) == Approx(0.18));
  CHECK(sdf_at("cylinder", v3(0.5, 0.5, 0.9)) == Approx(0.22));
  CHECK(sdf_at("cylinder", v3(0.5 + 0.12 + 0.03, 0.5, 0.68 + 0.04)) == Approx(0.05));  // rim: 3-4-5
  // sphere
  CHECK(sdf_at("sphere", v3(0.5, 0.9, 0.5)) == Approx(0.2));
  // mug: the cavity centre is outside, 0.105 from the wall; a wall point is inside.
  CHECK(sdf_at("mug", v3(0.5, 0.5, 0.5)) == Approx(0.105));
  CHECK(sdf_at("mug", v3(0.5 + 0.1125, 0.5, 0.4)) == Approx(-0.0075));
  CHECK(sdf_at("mug", v3(0.5, 0.5, 0.33)) == Approx(-0.01));        // in the bottom
  CHECK(sdf_at("mug", v3(0.5 + 0.12 + 0.08, 0.5, 0.5)) < 0.0);      // inside the handle's tube
  CHECK(sdf_at("mug", v3(0.5 + 0.12 + 0.04, 0.5, 0.5)) > 0.0);      // the handle's hole
  // dumbbell: ball of 0.12 at x = 0.28; bar of radius 0.04
  CHECK(sdf_at("dumbbell", v3(0.28, 0.5, 0.9)) == Approx(0.28));
  CHECK(sdf_at("dumbbell", v3(0.5, 0.5, 0.6)) == Approx(0.06));
  CHECK(sdf_at("dumbbell", v3(0.5, 0.5, 0.5)) < 0.0);
}

TEST_CASE("SDF gradients match finite differences and have unit length", "[objects]") {
  // Central differences with step h have error O(h^2 * curvature) on smooth
  // pieces; points where the one-sided differences disagree (a kink of the SDF
  // within h) are skipped, and at least 90% of the points must be checked.
  for (const auto& info : bundled_objects()) {
    const double h = 1e-6 * (info.workspace_upper - info.workspace_lower).maxCoeff();
    const Eigen::MatrixXd P = random_points(info, 400, 7);
    const Eigen::MatrixXd G = sdf_gradient(info.name, P);
    const Eigen::VectorXd f = signed_distance(info.name, P);
    int checked = 0;
    for (Eigen::Index j = 0; j < P.cols(); ++j) {
      Eigen::VectorXd fd(info.dim);
      bool smooth = true;
      for (int d = 0; d < info.dim; ++d) {
        Eigen::MatrixXd Q(info.dim, 2);
        Q.col(0) = P.col(j);
        Q.col(1) = P.col(j);
        Q(d, 0) += h;
        Q(d, 1) -= h;
        const Eigen::VectorXd fq = signed_distance(info.name, Q);
        const double fwd = (fq(0) - f(j)) / h, bwd = (f(j) - fq(1)) / h;
        if (std::abs(fwd - bwd) > 1e-3) smooth = false;
        fd(d) = (fq(0) - fq(1)) / (2.0 * h);
      }
      CHECK(G.col(j).norm() == Approx(1.0).margin(1e-12));
      if (!smooth) continue;
      ++checked;
      INFO(info.name << " at " << P.col(j).transpose());
      CHECK((fd - G.col(j)).norm() < 1e-5);
      if (info.sdf_exact) CHECK(fd.norm() == Approx(1.0).margin(1e-5));  // eikonal |grad f| = 1
    }
    INFO(info.name);
    CHECK(checked >= 360);
  }
}

TEST_CASE("exact SDFs: stepping along the gradient lands on the surface", "[objects]") {
  // For an exact SDF the closest surface point of p is p - f(p) grad f(p); for a
  // mere bound this fails. Checked on the exact objects everywhere, and on the
  // dumbbell (a union: exact outside) at outside points.
  for (const auto& info : bundled_objects()) {
    if (!info.sdf_exact && info.name != "dumbbell") continue;
    const Eigen::MatrixXd P = random_points(info, 300, 11);
    const Eigen::VectorXd f = signed_distance(info.name, P);
    const Eigen::MatrixXd G = sdf_gradient(info.name, P);
    const double scale = (info.workspace_upper - info.workspace_lower).maxCoeff();
    for (Eigen::Index j = 0; j < P.cols(); ++j) {
      if (!info.sdf_exact && f(j) <= 0.0) continue;
      const Eigen::VectorXd q = P.col(j) - f(j) * G.col(j);
      INFO(info.name << " from " << P.col(j).transpose());
      CHECK(std::abs(signed_distance(info.name, q)(0)) < 1e-9 * scale);
    }
  }
}

TEST_CASE("bound SDFs are 1-Lipschitz with the right sign", "[objects]") {
  // |f(p) - f(q)| <= |p - q| for every pair; sign checked at the closed-form points above.
  for (const char* name : {"mug", "dumbbell"}) {
    const auto& info = find_object(name);
    const Eigen::MatrixXd P = random_points(info, 200, 3);
    const Eigen::VectorXd f = signed_distance(name, P);
    for (Eigen::Index i = 0; i < P.cols(); ++i) {
      for (Eigen::Index j = i + 1; j < P.cols(); ++j) {
        REQUIRE(std::abs(f(i) - f(j)) <= (P.col(i) - P.col(j)).norm() + 1e-12);
      }
    }
  }
}
