// Expected centre of mass (eq. 14): closed forms on synthetic fields, symmetry,
// degenerate fields, and a real GP on the bundled circle.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/center_of_mass.h"
#include "gpis/grasp/mvn_cdf.h"
#include "grasp/real_gp.h"

using namespace gpis::grasp;

namespace {
Workspace box(double x0, double x1, double y0, double y1) {
  Workspace w;
  w.lower = Eigen::Vector2d(x0, y0);
  w.upper = Eigen::Vector2d(x1, y1);
  return w;
}
// G(z) = int_{-inf}^z Phi = z Phi(z) + phi(z);  H(z) = int_{-inf}^z u Phi(u) du
//      = ((z^2 - 1) Phi(z) + z phi(z)) / 2 (differentiate both to check).
double G(double z) { return z * normal_cdf(z) + normal_pdf(z); }
double H(double z) { return 0.5 * ((z * z - 1.0) * normal_cdf(z) + z * normal_pdf(z)); }
}  // namespace

TEST_CASE("centre of mass of a half-plane field matches the closed form", "[com]") {
  // mu(x) = x - a, sigma const on [0, L] x [0, 1]: D = Phi((a - x) / sigma).
  // With u = (a - x)/sigma: int D dx = s [G(a/s) - G((a-L)/s)] and
  // int x D dx = s [a (G(a/s) - G((a-L)/s)) - s (H(a/s) - H((a-L)/s))].
  const double a = 4.0, s = 1.0, L = 10.0;
  const int R = 400;
  const Workspace w = box(0.0, L, 0.0, 1.0);
  const Eigen::MatrixXd cells = workspace_cells(w, R);
  REQUIRE(cells.cols() == R * R);
  const Eigen::VectorXd mean = cells.row(0).transpose().array() - a;
  const Eigen::VectorXd var = Eigen::VectorXd::Constant(cells.cols(), s * s);
  const double measure = (L / R) * (1.0 / R);
  const FieldCenterOfMass c = center_of_mass_from_field(cells, mean, var, measure);
  const double zh = a / s, zl = (a - L) / s;
  const double mass = s * (G(zh) - G(zl));
  const double first = s * (a * (G(zh) - G(zl)) - s * (H(zh) - H(zl)));
  REQUIRE_FALSE(c.degenerate);
  // Midpoint rule, h = 0.025: error <= L h^2 max|g''| / 24 ~ 6e-4 on integrals of size ~4-16,
  // i.e. relative ~1e-4; the tolerances below are 10x that.
  CHECK(c.expected_size == Approx(mass).epsilon(1e-3));
  CHECK(c.mean(0) == Approx(first / mass).epsilon(1e-3));
  CHECK(c.mean(1) == Approx(0.5).epsilon(1e-12));  // symmetric in y
}

TEST_CASE("centre of mass of a symmetric field is its centre", "[com]") {
  // Disc-like mean and a variance that is itself symmetric about the workspace centre.
  const Workspace w = box(-2.0, 4.0, 1.0, 5.0);
  const Eigen::Vector2d centre(1.0, 3.0);
  const Eigen::MatrixXd cells = workspace_cells(w, 60);
  Eigen::VectorXd mean(cells.cols()), var(cells.cols());
  for (Eigen::Index i = 0; i < cells.cols(); ++i) {
    const Eigen::Vector2d d(cells(0, i) - centre(0), cells(1, i) - centre(1));
    mean(i) = d.norm() - 1.2;
    var(i) = 0.05 + 0.1 * d.squaredNorm();
  }
  const FieldCenterOfMass c = center_of_mass_from_field(cells, mean, var, 0.01);
  CHECK(c.mean(0) == Approx(centre(0)).margin(1e-10));
  CHECK(c.mean(1) == Approx(centre(1)).margin(1e-10));
  CHECK(c.zero_variance_cells == 0);
}

TEST_CASE("zero variance uses the indicator, an empty object is flagged", "[com]") {
  const Workspace w = box(0.0, 2.0, 0.0, 2.0);
  const Eigen::MatrixXd cells = workspace_cells(w, 4);  // centres 0.25, 0.75, 1.25, 1.75
  Eigen::VectorXd mean = Eigen::VectorXd::Ones(cells.cols());
  const Eigen::VectorXd var = Eigen::VectorXd::Zero(cells.cols());
  const FieldCenterOfMass empty = center_of_mass_from_field(cells, mean, var, 0.25);
  CHECK(empty.degenerate);
  CHECK(empty.mean.array().isNaN().all());
  CHECK(empty.expected_size == 0.0);
  CHECK(empty.zero_variance_cells == 16);
  mean(0) = -1.0;  // cell (0.25, 0.25)
  mean(5) = -1.0;  // cell (0.75, 0.75)
  const FieldCenterOfMass two = center_of_mass_from_field(cells, mean, var, 0.25);
  CHECK_FALSE(two.degenerate);
  CHECK(two.mean(0) == Approx(0.5));
  CHECK(two.mean(1) == Approx(0.5));
  CHECK(two.expected_size == Approx(0.5));
  CHECK_THROWS_AS(workspace_cells(w, 0), gpis::Error);
  CHECK_THROWS_AS(center_of_mass_from_field(cells, mean, -var.array() - 1.0, 0.25), gpis::Error);
}

TEST_CASE("centre of mass of the bundled circle from a fitted GP", "[com]") {
  // Disc of radius 7 centred at (13, 13) (the bundled "circle"), all 25 x 25 nodes observed,
  // low noise: by symmetry of the object and of the 25 x 25 grid about (13, 13)
  // the COM is (13, 13) up to the noise (sigma = 1e-3 per node shifts the mean
  // field by ~1e-3, hence the COM by well under 0.05); the expected area is
  // pi 7^2 up to the discretisation of the boundary band (a few percent).
  const gpis::gp::GaussianProcess gp = realgp::circle_gp(1e-3);
  Workspace w = box(1.0, 25.0, 1.0, 25.0);
  CenterOfMassOptions o;
  o.resolution = 96;  // cells of 0.25, symmetric about 13
  const FieldCenterOfMass c = expected_center_of_mass(gp, w, o);
  REQUIRE_FALSE(c.degenerate);
  CHECK(std::abs(c.mean(0) - 13.0) < 0.05);
  CHECK(std::abs(c.mean(1) - 13.0) < 0.05);
  CHECK(c.expected_size == Approx(M_PI * 49.0).epsilon(0.05));
  // The fast path (kernel Gram + back-end variance) reproduces GaussianProcess::predict.
  const gpis::gp::Prediction p = gp.predict(c.cells, false);
  Eigen::VectorXd D(p.mean.size());
  for (Eigen::Index i = 0; i < D.size(); ++i)
    D(i) = p.variance(i) > 0.0 ? normal_cdf(-p.mean(i) / std::sqrt(p.variance(i))) : (p.mean(i) < 0.0 ? 1.0 : 0.0);
  CHECK((D - c.inside_probability).cwiseAbs().maxCoeff() < 1e-8);
}

TEST_CASE("centre-of-mass grids: per-axis resolutions, nodes or cell centres", "[com]") {
  const Workspace w = box(0.0, 4.0, 1.0, 2.0);
  // 4 x 2 cell centres: x at 0.5, 1.5, 2.5, 3.5 and y at 1.25, 1.75; cells of 1 x 0.5.
  const WorkspaceGrid centres = workspace_grid(w, Eigen::Vector2i(4, 2));
  REQUIRE(centres.points.cols() == 8);
  CHECK(centres.cell_measure == Approx(0.5));
  CHECK(centres.points.col(0) == Eigen::Vector2d(0.5, 1.25));
  CHECK(centres.points.col(3) == Eigen::Vector2d(3.5, 1.25));  // x fastest
  CHECK(centres.points.col(4) == Eigen::Vector2d(0.5, 1.75));
  // 5 x 3 nodes on both faces: x at 0..4 step 1, y at 1, 1.5, 2; each stands for 1 x 0.5.
  const WorkspaceGrid nodes = workspace_grid(w, Eigen::Vector2i(5, 3), GridPoints::Nodes);
  REQUIRE(nodes.points.cols() == 15);
  CHECK(nodes.cell_measure == Approx(0.5));
  CHECK(nodes.points.col(0) == Eigen::Vector2d(0.0, 1.0));
  CHECK(nodes.points.col(14) == Eigen::Vector2d(4.0, 2.0));
  CHECK(nodes.points.col(7) == Eigen::Vector2d(2.0, 1.5));
  // The same square resolution as workspace_cells.
  CHECK(workspace_grid(w, Eigen::Vector2i(6, 6)).points == workspace_cells(w, 6));
  CHECK_THROWS_AS(workspace_grid(w, Eigen::Vector3i(2, 2, 2)), gpis::Error);
  CHECK_THROWS_AS(workspace_grid(w, Eigen::Vector2i(1, 3), GridPoints::Nodes), gpis::Error);
  CHECK_THROWS_AS(workspace_grid(w, Eigen::Vector2i(0, 3)), gpis::Error);

  // From a fitted GP: the per-axis node grid gives the field's own eq. 14 on those nodes.
  const gpis::gp::GaussianProcess gp = realgp::circle_gp(1e-3);
  CenterOfMassOptions o;
  o.resolution_per_axis = Eigen::Vector2i(49, 25);
  o.points = GridPoints::Nodes;
  const Workspace box25 = box(1.0, 25.0, 1.0, 25.0);
  const FieldCenterOfMass c = expected_center_of_mass(gp, box25, o);
  REQUIRE(c.cells.cols() == 49 * 25);
  CHECK(c.resolution_per_axis == Eigen::Vector2i(49, 25));
  CHECK(c.cells.col(0) == Eigen::Vector2d(1.0, 1.0));
  CHECK(c.cells.col(49 * 25 - 1) == Eigen::Vector2d(25.0, 25.0));
  const gpis::gp::Prediction p = gp.predict(c.cells, false);
  const FieldCenterOfMass direct = center_of_mass_from_field(c.cells, p.mean, p.variance, 0.5 * 1.0);
  CHECK((direct.mean - c.mean).norm() < 1e-8);
  CHECK(c.expected_size == Approx(direct.expected_size).epsilon(1e-8));
  CHECK(std::abs(c.mean(0) - 13.0) < 0.05);  // symmetric nodes about 13 on both axes
  CHECK(std::abs(c.mean(1) - 13.0) < 0.05);
}
