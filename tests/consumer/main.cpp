// A downstream program built against the installed gpis (find_package(gpis)): it fits a 1-D GP
// and checks the posterior mean at a training point against the closed form for one observation,
// then uses the embedding calls of issue 19 as an outside program would: the noise scale's
// bounds after construction, a line of action by its two end points, and a centre-of-mass grid
// with its own resolution per axis on nodes.
#include <cmath>
#include <iostream>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/center_of_mass.h"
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
  std::cout << "consumer: embedding calls " << (failures == 0 ? "OK" : "FAILED") << "\n";
  return failures == 0 ? 0 : 1;
}
