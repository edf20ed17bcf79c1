#pragma once
// Shared helpers of the libgp benchmarks: synthetic signed-distance data and timing.
#include <chrono>
#include <cmath>
#include <fstream>
#include <random>
#include <string>

#include "gpis/gp/training_data.h"

namespace gpis::bench {

// n noisy samples of the signed distance to a unit circle (2-D) or sphere (3-D)
// in [-2, 2]^dim, with per-point noise sigma in [0.01, 0.05].
inline gp::TrainingData sphere_sdf(int n, int dim, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-2, 2), s(0.01, 0.05);
  std::normal_distribution<double> z;
  gp::TrainingData d;
  d.dim = dim;
  d.X.resize(dim, n);
  d.y.resize(n);
  d.noise_var.resize(n);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < dim; ++k) d.X(k, i) = u(rng);
    const double sigma = s(rng);
    d.y[i] = d.X.col(i).norm() - 1 + sigma * z(rng);
    d.noise_var[i] = sigma * sigma;
  }
  return d;
}

inline void write_csv(const gp::TrainingData& d, const std::string& path) {
  std::ofstream out(path);
  out.precision(17);
  out << (d.dim == 2 ? "x,y,f,noise\n" : "x,y,z,f,noise\n");
  for (Eigen::Index i = 0; i < d.X.cols(); ++i) {
    for (int k = 0; k < d.dim; ++k) out << d.X(k, i) << ",";
    out << d.y[i] << "," << std::sqrt(d.noise_var[i]) << "\n";
  }
}

template <class F>
double best_seconds(int repeats, F&& f) {
  double best = INFINITY;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

}  // namespace gpis::bench
