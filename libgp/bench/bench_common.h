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

// Points on a torus (major radius 1, minor 0.35), area-uniform, n/3 of them with
// their two offsets at +-eps along the normal (f = +-eps): 3-D surface data of an
// object, as a scan gives it. Noise variance noise_var on every value.
constexpr double kTorusMajor = 1.0, kTorusMinor = 0.35;
constexpr double kTorusArea = 4 * 3.14159265358979323846 * 3.14159265358979323846 * kTorusMajor * kTorusMinor;

inline gp::TrainingData torus_shell(Eigen::Index n, double eps, std::uint64_t seed, double noise_var = 1e-4) {
  constexpr double pi = 3.14159265358979323846;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const Eigen::Index base = n / 3;
  gp::TrainingData d;
  d.dim = 3;
  d.X.resize(3, 3 * base);
  d.y.resize(3 * base);
  d.noise_var = Eigen::VectorXd::Constant(3 * base, noise_var);
  for (Eigen::Index i = 0; i < base;) {
    const double a = 2 * pi * u(rng), b = 2 * pi * u(rng);
    // area element (R + r cos b): rejection against its maximum
    if (u(rng) * (kTorusMajor + kTorusMinor) > kTorusMajor + kTorusMinor * std::cos(b)) continue;
    const Eigen::Vector3d normal(std::cos(b) * std::cos(a), std::cos(b) * std::sin(a), std::sin(b));
    const Eigen::Vector3d p = Eigen::Vector3d(kTorusMajor * std::cos(a), kTorusMajor * std::sin(a), 0) + kTorusMinor * normal;
    for (int layer = 0; layer < 3; ++layer) {
      const double f = (layer - 1) * eps;
      d.X.col(3 * i + layer) = p + f * normal;
      d.y[3 * i + layer] = f;
    }
    ++i;
  }
  return d;
}

// Support radius of a compact kernel with about `neighbours` torus_shell points
// within it (three layers over the area).
inline double torus_support_for(Eigen::Index n, double neighbours) {
  return std::sqrt(neighbours * kTorusArea / (static_cast<double>(n) * 3.14159265358979323846));
}

// q query points near the data: random data points moved by up to +-jitter per coordinate.
inline Eigen::MatrixXd near_data_queries(const gp::TrainingData& d, Eigen::Index q, double jitter, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<Eigen::Index> pick(0, d.X.cols() - 1);
  std::uniform_real_distribution<double> u(-jitter, jitter);
  Eigen::MatrixXd Q(d.dim, q);
  for (Eigen::Index i = 0; i < q; ++i) {
    const Eigen::Index j = pick(rng);
    for (int k = 0; k < d.dim; ++k) Q(k, i) = d.X(k, j) + u(rng);
  }
  return Q;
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
