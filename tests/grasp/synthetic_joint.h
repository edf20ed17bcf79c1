#pragma once
// Synthetic joint Gaussians of (f, grad f) for the grasp tests, written
// directly from the squared-exponential covariance (independent of libgp):
//   k(p, q)                 = s2 exp(-|p-q|^2 / (2 l^2))
//   cov(f(p), d_j f(q))     = k(p, q) (p_j - q_j) / l^2
//   cov(d_i f(p), d_j f(q)) = k(p, q) (delta_ij / l^2 - (p_i - q_i)(p_j - q_j) / l^4)
// The mean is the signed distance of a disc/ball (centre c, radius r), which
// crosses zero on the line when the line hits the ball: m(q) = |q - c| - r,
// grad m = (q - c)/|q - c|. Ordering as gp::JointPrediction.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "gpis/gp/gaussian_process.h"

namespace synthetic {

inline gpis::gp::JointPrediction se_joint(const Eigen::MatrixXd& Q, double s2, double ell,
                                          const Eigen::VectorXd& centre, double radius) {
  const int dim = static_cast<int>(Q.rows());
  const Eigen::Index T = Q.cols();
  gpis::gp::JointPrediction J;
  J.dim = dim;
  J.T = T;
  J.with_gradient = true;
  const Eigen::Index n = T * (dim + 1);
  J.mean.resize(n);
  J.cov.resize(n, n);
  const double l2 = ell * ell;
  for (Eigen::Index t = 0; t < T; ++t) {
    const Eigen::VectorXd d = Q.col(t) - centre;
    const double norm = d.norm();
    J.mean(t) = norm - radius;
    for (int i = 0; i < dim; ++i) J.mean(T + t * dim + i) = d(i) / norm;
  }
  for (Eigen::Index p = 0; p < T; ++p)
    for (Eigen::Index q = 0; q < T; ++q) {
      const Eigen::VectorXd d = Q.col(p) - Q.col(q);
      const double k = s2 * std::exp(-d.squaredNorm() / (2.0 * l2));
      J.cov(p, q) = k;
      for (int j = 0; j < dim; ++j) {
        J.cov(p, T + q * dim + j) = k * d(j) / l2;   // cov(f(p), d_j f(q))
        J.cov(T + q * dim + j, p) = k * d(j) / l2;
        for (int i = 0; i < dim; ++i)
          J.cov(T + p * dim + i, T + q * dim + j) =
              k * ((i == j ? 1.0 / l2 : 0.0) - d(i) * d(j) / (l2 * l2));
      }
    }
  return J;
}

// Points a + t * u, t = 0..length in T even steps.
inline Eigen::MatrixXd line_points(const Eigen::VectorXd& a, const Eigen::VectorXd& u,
                                   double length, Eigen::Index T) {
  Eigen::MatrixXd Q(a.size(), T);
  for (Eigen::Index k = 0; k < T; ++k)
    Q.col(k) = a + u * (length * static_cast<double>(k) / static_cast<double>(T - 1));
  return Q;
}

// A symmetric square root S^(1/2) from the eigen-decomposition (negative
// eigenvalues from round-off clipped at 0): the tests' own sampling route,
// independent of the library's Cholesky factors.
inline Eigen::MatrixXd sqrt_psd(const Eigen::MatrixXd& S) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
         es.eigenvectors().transpose();
}

// N samples (columns) of N(m, S) via sqrt_psd.
inline Eigen::MatrixXd sample(const Eigen::VectorXd& m, const Eigen::MatrixXd& S, Eigen::Index N,
                              std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd Z(m.size(), N);
  for (Eigen::Index j = 0; j < N; ++j)
    for (Eigen::Index i = 0; i < m.size(); ++i) Z(i, j) = nd(rng);
  return (sqrt_psd(S) * Z).colwise() + m;
}

}  // namespace synthetic
