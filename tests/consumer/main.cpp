// A downstream program built against the installed gpis (find_package(gpis)): it fits a 1-D GP
// and checks the posterior mean at a training point against the closed form for one observation,
// then uses the embedding calls of issue 19 as an outside program would: the noise scale's
// bounds after construction, a line of action by its two end points, and a centre-of-mass grid
// with its own resolution per axis on nodes, a contact's 3-D tangent frame, and unit-length
// friction-cone edges in Ferrari-Canny.
#include <cmath>
#include <iostream>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/center_of_mass.h"
#include "gpis/grasp/ferrari_canny.h"
#include "gpis/grasp/line_of_action.h"

namespace {
int failures = 0;
void check(bool ok, const char* what) {
  if (!ok) {
    std::cout << "consumer: FAILED " << what << "\n";
    ++failures;
  }
}
}  // namespace

int main() {
  gpis::gp::TrainingData d;
  d.dim = 1;
  d.X = Eigen::MatrixXd::Constant(1, 1, 0.0);
  d.y = Eigen::VectorXd::Constant(1, 1.0);
  d.noise_var = Eigen::VectorXd::Constant(1, 0.25);
  gpis::gp::GpOptions options;
  options.mean = gpis::gp::PriorMean::Parse("zero");
  options.learn_noise = true;
  gpis::gp::GaussianProcess gp(gpis::gp::Kernel::Create("se", 1), d, options);
  gp.fit();
  const double mean = gp.predict_mean(d.X)[0];
  const double expected = 1.0 / (1.0 + 0.25);  // k(0,0) y / (k(0,0) + noise)
  std::cout << "consumer: mean " << mean << " expected " << expected << "\n";
  check(std::abs(mean - expected) < 1e-12, "closed-form posterior mean");

  gp.set_noise_bounds(std::log(0.5), std::log(2.0));
  check(gp.upper_bounds()[gp.num_params() - 1] == std::log(2.0), "noise bounds after construction");

  const Eigen::Vector3d a(0, 0, 0), b(1, 2, 2);
  const auto line = gpis::grasp::discretise_segment(a, b, 4);
  check(line.size() == 4 && line.length == 3.0 && line.points.col(3) == Eigen::VectorXd(b), "line by end points");

  const gpis::grasp::Workspace w{Eigen::Vector2d(0, 0), Eigen::Vector2d(4, 1)};
  const auto grid = gpis::grasp::workspace_grid(w, Eigen::Vector2i(5, 2), gpis::grasp::GridPoints::Nodes);
  check(grid.points.cols() == 10 && grid.cell_measure == 1.0 && grid.points.col(9) == Eigen::Vector2d(4, 1),
        "per-axis node grid");
  // n = e_z: its smallest component is x (the first of the tie), t1 = n x e_x = e_y, t2 = n x t1.
  const auto frame = gpis::grasp::tangent_frame(Eigen::Vector3d(0, 0, 1));
  check(frame.t1 == Eigen::Vector3d(0, 1, 0) && frame.t2 == Eigen::Vector3d(-1, 0, 0), "tangent frame");
  gpis::grasp::Grasp g;
  g.dim = 3;
  g.friction = 0.5;
  g.contacts = {Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(0, 0, 1)};
  g.normals = {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, -1)};
  g.center_of_mass = Eigen::Vector3d::Zero();
  g.torsion = 0.1;
  gpis::grasp::FerrariCannyOptions unit;
  unit.edges = gpis::grasp::EdgeNormalisation::UnitEdge;
  const Eigen::MatrixXd edges = gpis::grasp::primitive_wrenches(g, unit);
  // the first edge of contact 0 is (n + tau t1) / |n + tau t1|, the cone built on tangent_frame(n)
  const Eigen::Vector3d first = (g.normals[0] + g.friction * frame.t1) / std::sqrt(1.0 + g.friction * g.friction);
  check((edges.col(0).head<3>() - first).norm() < 1e-15, "unit cone edge on the tangent frame");
  const double q_unit = gpis::grasp::ferrari_canny(g, unit).quality, q = gpis::grasp::ferrari_canny(g).quality;
  check(q > 0.0 && std::abs(q_unit - q / std::sqrt(1.25)) < 1e-12 * q, "unit-edge quality = quality / sqrt(1 + tau^2)");
  std::cout << "consumer: embedding calls " << (failures == 0 ? "OK" : "FAILED") << "\n";
  return failures == 0 ? 0 : 1;
}
