#pragma once
// A real fitted GP for the grasp tests without the inputs library: the bundled
// "circle" (disc of radius 7 centred at (13, 13)) as a 25 x 25 TSDF on the
// grid [1, 25]^2 (truncation 1 grid unit, like the seed objects), every node
// observed, Gaussian noise of the given standard deviation (seeded), SE kernel
// with sigma_f = 1 and length scale 2 grid cells (fixed).
#include <cmath>
#include <random>

#include "gpis/gp/gaussian_process.h"

namespace realgp {

// Nodes with y <= max_row only (max_row < 25: the top of the disc is unobserved,
// like a view from below).
inline gpis::gp::TrainingData circle_tsdf(double noise_std, int max_row = 25, std::uint64_t seed = 1) {
  gpis::gp::TrainingData d;
  d.dim = 2;
  const int n = 25 * max_row;
  d.X.resize(2, n);
  d.y.resize(n);
  d.noise_var = Eigen::VectorXd::Constant(n, noise_std * noise_std);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  int i = 0;
  for (int x = 1; x <= 25; ++x)
    for (int y = 1; y <= max_row; ++y, ++i) {
      d.X(0, i) = x;
      d.X(1, i) = y;
      const double f = std::hypot(x - 13.0, y - 13.0) - 7.0;
      d.y(i) = std::clamp(f, -1.0, 1.0) + noise_std * nd(rng);
    }
  return d;
}

inline gpis::gp::GaussianProcess circle_gp(double noise_std, double length = 2.0, int max_row = 25) {
  gpis::gp::GaussianProcess gp(gpis::gp::Kernel::Create("se", 2), circle_tsdf(noise_std, max_row));
  Eigen::VectorXd theta = gp.log_params();
  theta(0) = 0.0;
  for (Eigen::Index p = 1; p < theta.size(); ++p) theta(p) = std::log(length);
  gp.set_log_params(theta);
  gp.fit();
  return gp;
}

}  // namespace realgp
