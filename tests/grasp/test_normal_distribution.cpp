// Projected-normal densities (S^1, S^2), gradient conditioning, eq. 13 marginal.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "grasp/grasp_fixtures.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/grasp_parameters.h"
#include "gpis/grasp/monte_carlo.h"
#include "gpis/grasp/normal_distribution.h"
#include "grasp/synthetic_joint.h"

using namespace gpis::grasp;

using grasp_fixtures::kPi;

namespace {
}

TEST_CASE("projected normal density integrates to 1 on S^1 and S^2", "[normal]") {
  // Independent check: midpoint rule with many nodes.
  Eigen::Matrix2d S2;
  S2 << 0.5, 0.3, 0.3, 0.4;
  for (const Eigen::Vector2d& m : {Eigen::Vector2d(0, 0), Eigen::Vector2d(1.0, -0.5), Eigen::Vector2d(3, 2)}) {
    const int n = 20000;
    double acc = 0.0;
    for (int i = 0; i < n; ++i) {
      const double th = -kPi + (i + 0.5) * 2 * kPi / n;
      acc += projected_normal_density(m, S2, Eigen::Vector2d(std::cos(th), std::sin(th)));
    }
    CHECK(acc * 2 * kPi / n == Approx(1.0).epsilon(1e-9));
  }
  Eigen::Matrix3d S3;
  S3 << 0.6, 0.2, -0.1, 0.2, 0.3, 0.05, -0.1, 0.05, 0.8;
  for (const Eigen::Vector3d& m : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.5, -1.0, 0.7)}) {
    // Midpoint rule in (polar angle, azimuth) with the sin(theta) area element
    // (smooth integrand, error O(h^2) ~ 1e-6 at 400 x 800 nodes).
    const int nt = 400, np = 800;
    double acc = 0.0;
    for (int i = 0; i < nt; ++i)
      for (int j = 0; j < np; ++j) {
        const double th = (i + 0.5) * kPi / nt, ph = -kPi + (j + 0.5) * 2 * kPi / np;
        const Eigen::Vector3d u(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
        acc += projected_normal_density(m, S3, u) * std::sin(th);
      }
    CHECK(acc * (kPi / nt) * (2 * kPi / np) == Approx(1.0).epsilon(1e-5));
  }
  // Isotropic zero-mean: uniform.
  CHECK(projected_normal_density(Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(),
                                 Eigen::Vector3d(0, 0, 1)) == Approx(1.0 / (4 * kPi)));
}

TEST_CASE("binned inward-normal distribution matches sampled directions", "[normal]") {
  // Sample x ~ N(m, S) with the tests' own square root; the inward normal of a
  // gradient g is -g/|g|, so the gradient Gaussian is N(-m, S).
  // Tolerance per bin: 4.5 binomial standard errors + 1e-6.
  const Eigen::Index N = 200000;
  {
    Eigen::Matrix2d S;
    S << 0.3, -0.1, -0.1, 0.2;
    const Eigen::Vector2d m(0.8, 0.3);
    DirectionBins bins;
    bins.dim = 2;
    bins.n_angle = 36;
    const auto d = inward_normal_distribution({-m, S}, bins);
    CHECK(d.quadrature_total == Approx(1.0).epsilon(1e-8));
    const Eigen::VectorXd h = histogram_directions(synthetic::sample(m, S, N, 3), bins);
    for (Eigen::Index b = 0; b < bins.size(); ++b) {
      const double p = d.probability(b);
      CHECK(std::abs(p - h(b)) <= 4.5 * std::sqrt(p * (1 - p) / N) + 1e-6);
    }
  }
  {
    Eigen::Matrix3d S;
    S << 0.2, 0.05, 0.0, 0.05, 0.1, 0.02, 0.0, 0.02, 0.3;
    const Eigen::Vector3d m(0.2, 0.9, -0.4);
    DirectionBins bins;
    bins.dim = 3;
    bins.n_polar = 8;
    bins.n_azimuth = 16;
    const auto d = inward_normal_distribution({-m, S}, bins);
    CHECK(d.quadrature_total == Approx(1.0).epsilon(1e-5));
    const Eigen::VectorXd h = histogram_directions(synthetic::sample(m, S, N, 4), bins);
    for (Eigen::Index b = 0; b < bins.size(); ++b) {
      const double p = d.probability(b);
      CHECK(std::abs(p - h(b)) <= 4.5 * std::sqrt(p * (1 - p) / N) + 1e-5);
    }
  }
}

TEST_CASE("gradient conditioned on f = 0 follows the Gaussian conditioning formula", "[normal]") {
  const Eigen::MatrixXd Q =
      synthetic::line_points(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), 2.0, 5);
  const auto J = synthetic::se_joint(Q, 0.04, 0.3, Eigen::Vector2d(1.0, 0.1), 0.4);
  const Eigen::Index t = 2;  // q = (1, 0): inside the disc
  const auto u = gradient_at(J, t, GradientConditioning::Unconditioned);
  const auto c = gradient_at(J, t, GradientConditioning::OnZeroValue);
  // For a stationary SE kernel f(q) and grad f(q) at the SAME point are
  // uncorrelated (d = 0 in cov(f, d_j f)), so conditioning leaves the gradient unchanged.
  CHECK(c.mean.isApprox(u.mean));
  CHECK(c.cov.isApprox(u.cov));
  CHECK(u.cov.isApprox(0.04 / 0.09 * Eigen::Matrix2d::Identity()));
  // A correlated case: build a joint by hand with cov(f, g) != 0.
  gpis::gp::JointPrediction K;
  K.dim = 2;
  K.T = 1;
  K.mean = Eigen::Vector3d(0.5, 1.0, -0.2);
  K.cov.resize(3, 3);
  K.cov << 1.0, 0.3, -0.2, 0.3, 0.5, 0.1, -0.2, 0.1, 0.4;
  const auto g = gradient_at(K, 0, GradientConditioning::OnZeroValue);
  CHECK(g.mean.isApprox(Eigen::Vector2d(1.0 - 0.3 * 0.5, -0.2 + 0.2 * 0.5)));
  Eigen::Matrix2d expect;
  expect << 0.5 - 0.09, 0.1 + 0.06, 0.1 + 0.06, 0.4 - 0.04;
  CHECK(g.cov.isApprox(expect));
}

TEST_CASE("eq. 13 marginal normal and grasp parameters on a disc", "[normal]") {
  const Eigen::Index T = 60;
  const Eigen::MatrixXd Q =
      synthetic::line_points(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), 2.0, T);
  const auto J = synthetic::se_joint(Q, 0.01, 0.3, Eigen::Vector2d(1.0, 0.1), 0.4);
  ContactOptions co;
  co.points_per_shift = 2048;
  const auto contact = first_contact_distribution(J, co);
  DirectionBins bins;
  bins.dim = 2;
  bins.n_angle = 72;
  const auto nd = marginal_normal_distribution(J, contact.probability, bins);
  CHECK(nd.probability.sum() == Approx(1.0));
  CHECK(nd.quadrature_total == Approx(1.0).epsilon(1e-6));
  const auto np = normal_parameters(nd);
  // The line hits the disc on its left side: the inward normal points roughly +x.
  CHECK(np.mean_direction.x() > 0.9);
  CHECK(np.expected_deviation >= 0.0);
  CHECK(np.expected_deviation <= 2.0);
  const auto cp = contact_parameters(Q, contact.probability, contact.p_miss);
  CHECK(cp.mean.y() == Approx(0.0).margin(1e-12));
  CHECK(std::abs(cp.mean.x() - (1.0 - std::sqrt(0.15))) < 0.1);
  // Measured, not asserted beyond sanity: distance of the f_k = 0 conditioned
  // marginal to the normals sampled at the first crossing.
  MonteCarloOptions mo;
  mo.samples = 100000;
  const auto mc = monte_carlo_first_contact(J, mo);
  const Eigen::VectorXd h = histogram_directions(mc.normals, bins);
  const double tv = 0.5 * (h - nd.probability).cwiseAbs().sum();
  WARN("normal TV (eq. 13 with f_k = 0 conditioning vs MC at first crossing): " << tv);
  CHECK(tv < 0.5);
}

TEST_CASE("contact parameters: closed form for two points", "[normal]") {
  Eigen::MatrixXd P(2, 2);
  P << 0.0, 1.0, 0.0, 0.0;
  const auto cp = contact_parameters(P, Eigen::Vector2d(0.25, 0.75), 0.2);
  CHECK(cp.mean.isApprox(Eigen::Vector2d(0.75, 0.0)));
  CHECK(cp.expected_deviation == Approx(0.25 * 0.75 + 0.75 * 0.25));
  CHECK_THROWS_AS(contact_parameters(P, Eigen::Vector2d::Zero()), gpis::Error);
}
