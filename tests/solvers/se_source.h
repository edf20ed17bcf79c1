#pragma once
// Test covariance source: squared-exponential kernel on 2-D points with
// heteroscedastic noise scaled by a learned factor, written out explicitly so
// the back ends can be checked against closed forms:
//   A_ij = sf^2 exp(-|x_i - x_j|^2 / (2 l^2)) + s^2 sigma_i^2 delta_ij,
//   theta = [log sf, log l, log s].
#include <Eigen/Dense>
#include <cmath>
#include <memory>
#include <random>

#include "gpis/solvers/solver.h"

namespace gpis_test {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

class SeSource final : public gpis::solvers::CovarianceSource {
 public:
  SeSource(MatrixXd X, VectorXd noise, VectorXd theta, bool persistent = true)
      : X_(std::move(X)), noise_(std::move(noise)), theta_(std::move(theta)), persistent_(persistent) {}
  static SeSource random(int n, std::uint64_t seed, VectorXd theta) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1), s(0.05, 0.15);
    MatrixXd X(2, n);
    VectorXd noise(n);
    for (int i = 0; i < n; ++i) {
      X(0, i) = u(rng), X(1, i) = u(rng);
      noise[i] = std::pow(s(rng), 2);
    }
    return SeSource(X, noise, std::move(theta));
  }
  double k(const Eigen::Ref<const VectorXd>& a, const Eigen::Ref<const VectorXd>& b) const {
    const double l = std::exp(theta_[1]);
    return std::exp(2 * theta_[0]) * std::exp(-(a - b).squaredNorm() / (2 * l * l));
  }
  MatrixXd cross(const MatrixXd& Q) const {  // K(X, Q)
    MatrixXd C(X_.cols(), Q.cols());
    for (Index j = 0; j < Q.cols(); ++j)
      for (Index i = 0; i < X_.cols(); ++i) C(i, j) = k(X_.col(i), Q.col(j));
    return C;
  }
  MatrixXd kernel_matrix() const { return cross(X_); }
  VectorXd sigma2() const { return std::exp(2 * theta_[2]) * noise_; }
  MatrixXd matrix() const { return kernel_matrix() + MatrixXd(sigma2().asDiagonal()); }
  const MatrixXd& X() const { return X_; }
  SeSource with_theta(const VectorXd& t) const { return SeSource(X_, noise_, t, persistent_); }

  Index size() const override { return X_.cols(); }
  int num_params() const override { return 3; }
  void assemble_lower(MatrixXd& A) const override { A = matrix(); }
  void multiply(const MatrixXd& X, MatrixXd& Y) const override { Y = matrix() * X; }
  MatrixXd block(const std::vector<Index>& rows, const std::vector<Index>& cols) const override {
    MatrixXd out(static_cast<Index>(rows.size()), static_cast<Index>(cols.size()));
    for (size_t i = 0; i < rows.size(); ++i)
      for (size_t j = 0; j < cols.size(); ++j)
        out(static_cast<Index>(i), static_cast<Index>(j)) = k(X_.col(rows[i]), X_.col(cols[j]));
    return out;
  }
  VectorXd noise_diagonal() const override { return sigma2(); }
  // dK/dlog sf = 2K; dK/dlog l = K * r^2 / l^2; dSigma/dlog s = 2 Sigma.
  VectorXd contract_param_gradient(const MatrixXd& W) const override {
    const MatrixXd Wf = W.selfadjointView<Eigen::Lower>();
    const MatrixXd K = kernel_matrix();
    const double l2 = std::exp(2 * theta_[1]);
    VectorXd g = VectorXd::Zero(3);
    for (Index j = 0; j < K.cols(); ++j)
      for (Index i = 0; i < K.rows(); ++i) {
        g[0] += Wf(i, j) * 2 * K(i, j);
        g[1] += Wf(i, j) * K(i, j) * (X_.col(i) - X_.col(j)).squaredNorm() / l2;
      }
    g[2] = 2 * Wf.diagonal().dot(sigma2());
    return g;
  }
  VectorXd contract_noise_gradient(const VectorXd& w) const override {
    VectorXd g = VectorXd::Zero(3);
    g[2] = 2 * w.dot(sigma2());
    return g;
  }
  std::shared_ptr<const CovarianceSource> persistent_copy() const override {
    if (!persistent_) return nullptr;
    return std::make_shared<SeSource>(*this);
  }

 private:
  MatrixXd X_;
  VectorXd noise_, theta_;
  bool persistent_;
};

}  // namespace gpis_test
