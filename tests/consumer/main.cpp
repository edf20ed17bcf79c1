// Fits a 1-D GP through the installed gpis and checks the posterior mean at a
// training point against the closed form for one observation.
#include <cmath>
#include <iostream>

#include "gpis/gp/gaussian_process.h"

int main() {
  gpis::gp::TrainingData d;
  d.dim = 1;
  d.X = Eigen::MatrixXd::Constant(1, 1, 0.0);
  d.y = Eigen::VectorXd::Constant(1, 1.0);
  d.noise_var = Eigen::VectorXd::Constant(1, 0.25);
  gpis::gp::GpOptions options;
  options.mean = gpis::gp::PriorMean::Parse("zero");
  gpis::gp::GaussianProcess gp(gpis::gp::Kernel::Create("se", 1), d, options);
  gp.fit();
  const double mean = gp.predict_mean(d.X)[0];
  const double expected = 1.0 / (1.0 + 0.25);  // k(0,0) y / (k(0,0) + noise)
  std::cout << "consumer: mean " << mean << " expected " << expected << "\n";
  return std::abs(mean - expected) < 1e-12 ? 0 : 1;
}
