// Joint Monte Carlo along a line: determinism, sample moments, first crossings.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/monte_carlo.h"
#include "grasp/synthetic_joint.h"

using namespace gpis::grasp;

namespace {
gpis::gp::JointPrediction small_joint(Eigen::Index T) {
  return synthetic::se_joint(
      synthetic::line_points(Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(1.0, 0.0), 2.0, T), 0.04,
      0.4, Eigen::Vector2d(1.0, 0.1), 0.4);
}
}  // namespace

TEST_CASE("joint sampling is deterministic for a seed", "[mc]") {
  const auto J = small_joint(6);
  const Eigen::MatrixXd a = sample_joint(J, 1000, 42), b = sample_joint(J, 1000, 42);
  CHECK(a == b);
  CHECK(a != sample_joint(J, 1000, 43));
  MonteCarloOptions o;
  o.samples = 5000;
  o.seed = 5;
  const auto r1 = monte_carlo_first_contact(J, o), r2 = monte_carlo_first_contact(J, o);
  CHECK(r1.contact_fraction == r2.contact_fraction);
  CHECK(r1.normals == r2.normals);
}

TEST_CASE("sample mean and covariance match the joint Gaussian", "[mc]") {
  const auto J = small_joint(5);  // n = 15: f at 5 points and 5 gradients
  const Eigen::Index N = 100000;
  double jitter = -1.0;
  const Eigen::MatrixXd X = sample_joint(J, N, 11, &jitter);
  CHECK(jitter >= 0.0);
  const Eigen::VectorXd m = X.rowwise().mean();
  const Eigen::MatrixXd C = (X.colwise() - m) * (X.colwise() - m).transpose() / double(N - 1);
  // 5 standard errors: se(mean_i) = sqrt(S_ii / N); se(cov_ij) ~ sqrt((S_ii S_jj + S_ij^2) / N).
  const Eigen::MatrixXd& S = J.cov;
  for (Eigen::Index i = 0; i < S.rows(); ++i) {
    CHECK(std::abs(m(i) - J.mean(i)) <= 5.0 * std::sqrt(S(i, i) / N) + 1e-12);
    for (Eigen::Index j = 0; j < S.rows(); ++j)
      CHECK(std::abs(C(i, j) - S(i, j)) <=
            5.0 * std::sqrt((S(i, i) * S(j, j) + S(i, j) * S(i, j)) / N) + jitter + 1e-12);
  }
}

TEST_CASE("Monte Carlo first crossings agree with the exact discrete distribution", "[mc]") {
  const Eigen::Index T = 20;
  const auto J = small_joint(T);
  MonteCarloOptions o;
  o.samples = 200000;
  const auto mc = monte_carlo_first_contact(J, o);
  ContactOptions co;
  co.points_per_shift = 8192;
  const auto d = first_contact_distribution(J, co);
  CHECK(mc.contact_fraction.sum() + mc.p_miss == Approx(1.0));
  CHECK(mc.normals.cols() == static_cast<Eigen::Index>(mc.contact_index.size()));
  // 4.5 binomial standard errors + 4.5 QMC standard errors (see test_contact_distribution).
  for (Eigen::Index k = 0; k < T; ++k) {
    const double p = d.probability(k);
    const double se = std::sqrt(std::max(p * (1 - p), 1e-12) / o.samples);
    if (p >= 1e-4) CHECK(std::abs(mc.contact_fraction(k) - p) <= 4.5 * (se + d.std_error(k)) + 1e-6);
  }
  for (Eigen::Index j = 0; j < mc.normals.cols(); ++j)
    CHECK(mc.normals.col(j).norm() == Approx(1.0));
}

TEST_CASE("near-deterministic line: normal at the crossing is the inward mean normal", "[mc]") {
  // Tiny variance: the crossing is where the disc's mean SDF crosses zero,
  // near x = 1 - sqrt(0.4^2 - 0.1^2), and the inward normal is -(q - c)/|q - c|.
  const Eigen::Index T = 200;
  const Eigen::MatrixXd Q =
      synthetic::line_points(Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(1.0, 0.0), 2.0, T);
  const auto J = synthetic::se_joint(Q, 1e-10, 0.3, Eigen::Vector2d(1.0, 0.1), 0.4);
  MonteCarloOptions o;
  o.samples = 200;
  const auto mc = monte_carlo_first_contact(J, o);
  REQUIRE(mc.p_miss == 0.0);
  const Eigen::Vector2d c(1.0, 0.1);
  for (std::size_t j = 0; j < mc.contact_index.size(); ++j) {
    const Eigen::Vector2d q = Q.col(mc.contact_index[j]);
    CHECK(std::abs(q.x() - (1.0 - std::sqrt(0.15))) <= 2.0 / (T - 1) + 1e-9);
    const Eigen::Vector2d inward = -(q - c).normalized();
    CHECK((mc.normals.col(static_cast<Eigen::Index>(j)) - inward).norm() <= 1e-3);
  }
}

TEST_CASE("low-rank joint factor reproduces the covariance within its reported residual", "[mc]") {
  const auto J = small_joint(40);  // n = 120, numerically low rank
  const JointFactor F = factor_joint(J);
  CHECK(F.rank == F.L.cols());
  CHECK(F.rank < J.cov.rows());
  const double max_var = J.cov.diagonal().maxCoeff();
  CHECK(F.residual_variance <= 1e-12 * max_var);
  // |cov - L L^T|_ij <= sqrt(R_ii R_jj) <= residual (R the PSD Schur complement), plus round-off.
  const Eigen::MatrixXd R = J.cov - F.L * F.L.transpose();
  CHECK(R.cwiseAbs().maxCoeff() <= F.residual_variance + 1e-13 * max_var);
}

TEST_CASE("Monte Carlo output does not depend on the thread count", "[mc]") {
  const auto J = small_joint(30);
  CHECK(sample_joint(J, 5000, 3, nullptr, 1) == sample_joint(J, 5000, 3, nullptr, 3));
  MonteCarloOptions o;
  o.samples = 20000;
  o.chunk = 1000;
  o.seed = 9;
  o.threads = 1;
  const auto a = monte_carlo_first_contact(J, o);
  o.threads = 4;
  const auto b = monte_carlo_first_contact(J, o);
  CHECK(a.contact_fraction == b.contact_fraction);
  CHECK(a.contact_index == b.contact_index);
  CHECK(a.normals == b.normals);
}
