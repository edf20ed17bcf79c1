#pragma once
// Small 3-D GP fits of exact signed distances for the grasp tests (fixed hyperparameters, no
// optimiser: fast): observations on an n^3 grid over [-2, 2]^3, SE kernel (or given, with its
// back end), sigma_f = 1, length (or support) 0.8, noise variance 1e-4 (or given); the sphere of
// radius 1 and a box at the origin.
#include <algorithm>
#include <cmath>
#include <functional>
#include <string>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/line_of_action.h"

namespace solidgp {

inline gpis::gp::GaussianProcess fit_sdf(const std::function<double(const Eigen::Vector3d&)>& sdf, int n,
                                        double noise_var = 1e-4, const std::string& kernel = "se",
                                        const std::string& solver = "dense") {
  gpis::gp::TrainingData d;
  d.dim = 3;
  d.X.resize(3, n * n * n);
  d.y.resize(n * n * n);
  int k = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int l = 0; l < n; ++l, ++k) {
        const Eigen::Vector3d x(-2.0 + 4.0 * i / (n - 1), -2.0 + 4.0 * j / (n - 1), -2.0 + 4.0 * l / (n - 1));
        d.X.col(k) = x;
        d.y[k] = sdf(x);
      }
  d.noise_var = Eigen::VectorXd::Constant(d.X.cols(), noise_var);
  gpis::gp::GpOptions options;
  options.solver.type = solver;
  gpis::gp::GaussianProcess g(gpis::gp::Kernel::Create(kernel, 3), d, options);
  Eigen::VectorXd theta = g.log_params();
  theta[0] = std::log(1.0);
  for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(0.8);
  g.set_log_params(theta);
  g.fit();
  return g;
}

inline gpis::grasp::Workspace cube() {
  gpis::grasp::Workspace w;
  w.lower = Eigen::Vector3d::Constant(-2.0);
  w.upper = Eigen::Vector3d::Constant(2.0);
  return w;
}

inline double sphere_sdf(const Eigen::Vector3d& x) { return x.norm() - 1.0; }

inline const Eigen::Vector3d& box_half() {
  static const Eigen::Vector3d half(1.0, 0.7, 0.5);
  return half;
}
inline double box_sdf(const Eigen::Vector3d& x) {
  const Eigen::Vector3d q = x.cwiseAbs() - box_half();
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

// Fibonacci points on the sphere of radius r.
inline Eigen::MatrixXd sphere_points(double r, int count) {
  Eigen::MatrixXd p(3, count);
  const double golden = 3.14159265358979323846 * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / count, rho = std::sqrt(1.0 - z * z);
    p.col(i) << r * rho * std::cos(golden * i), r * rho * std::sin(golden * i), r * z;
  }
  return p;
}

}  // namespace solidgp
