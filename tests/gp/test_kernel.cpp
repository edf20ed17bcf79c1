// Kernels: closed forms, and every derivative against central finite differences.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "gpis/error.h"
#include "gpis/gp/kernel.h"

using gpis::gp::Kernel;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

// Central differences have error O(h^2 f'''), round-off O(eps f / h); with
// h = 1e-5 on O(1) quantities the difference is good to ~1e-8, so 1e-6 relative
// (plus 1e-8 absolute) leaves margin without hiding a wrong formula (errors of a
// wrong term are O(1)).
constexpr double kStep = 1e-5;
bool close(double a, double b) { return std::abs(a - b) <= 1e-6 * std::max(1.0, std::abs(b)) + 1e-8; }

struct Case {
  std::string name;
  int dim;
  bool ard;
};

std::vector<Case> all_cases() {
  std::vector<Case> cases;
  for (const auto& n : Kernel::Names())
    for (int d = 1; d <= 3; ++d)
      for (bool ard : {false, true}) cases.push_back({n, d, ard});
  return cases;
}

// Hyperparameters that keep the test pair well inside a compact support.
std::unique_ptr<Kernel> make_kernel(const Case& c, std::mt19937_64& rng) {
  auto k = Kernel::Create(c.name, c.dim, c.ard);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  VectorXd theta(k->num_params());
  theta[0] = u(rng);
  for (int p = 1; p < k->num_params(); ++p) theta[p] = std::log(2.0) + u(rng);
  k->set_log_params(theta);
  return k;
}

VectorXd random_point(int dim, std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  VectorXd x(dim);
  for (int i = 0; i < dim; ++i) x[i] = u(rng);
  return x;
}

MatrixXd block_of(const Kernel& k, const VectorXd& x, const VectorXd& y) {
  MatrixXd B(k.dim() + 1, k.dim() + 1);
  k.block(x.data(), y.data(), B);
  return B;
}

}  // namespace

TEST_CASE("kernel closed forms", "[kernel]") {
  const double sf = 1.3, l = 0.7;
  VectorXd theta(2);
  theta << std::log(sf), std::log(l);
  VectorXd x(3), y(3);
  x << 0.1, -0.2, 0.3;
  y << -0.15, 0.05, 0.12;
  const double r = (x - y).norm() / l, s = r * r;
  auto check = [&](const std::string& name, double expected) {
    auto k = Kernel::Create(name, 3, false);
    k->set_log_params(theta);
    INFO(name);
    CHECK(k->value(x.data(), y.data()) == Approx(expected).epsilon(1e-13));
  };
  check("se", sf * sf * std::exp(-0.5 * s));  // eq. 5
  check("matern32", sf * sf * (1 + std::sqrt(3.0) * r) * std::exp(-std::sqrt(3.0) * r));
  check("matern52", sf * sf * (1 + std::sqrt(5.0) * r + 5 * s / 3) * std::exp(-std::sqrt(5.0) * r));
  // Thin plate in its implicit-surface form 2 r^3 - 3 R r^2 + R^3, here normalised by R^3.
  const double R = l, rr = (x - y).norm();
  check("thinplate", sf * sf * (2 * rr * rr * rr - 3 * R * rr * rr + R * R * R) / (R * R * R));
  check("wendland2", sf * sf * std::pow(1 - r, 4) * (4 * r + 1));
  check("wendland4", sf * sf * std::pow(1 - r, 6) * (35 * r * r + 18 * r + 3) / 3);
  // Compact support: zero beyond the radius.
  VectorXd far = x;
  far[0] += 2 * l;
  for (const char* name : {"thinplate", "wendland2", "wendland4"}) {
    auto k = Kernel::Create(name, 3, false);
    k->set_log_params(theta);
    CHECK(k->value(x.data(), far.data()) == 0.0);
    CHECK(k->support_radius() == Approx(l));
  }
}

TEST_CASE("kernel derivatives match finite differences", "[kernel]") {
  std::mt19937_64 rng(42);
  for (const auto& c : all_cases()) {
    INFO(c.name << " dim " << c.dim << " ard " << c.ard);
    auto k = make_kernel(c, rng);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd x = random_point(c.dim, rng, 0.6), y = random_point(c.dim, rng, 0.6);
      const int d = c.dim;
      const MatrixXd B = block_of(*k, x, y);
      REQUIRE(B(0, 0) == Approx(k->value(x.data(), y.data())).epsilon(1e-14));
      for (int i = 0; i < d; ++i) {
        VectorXd xp = x, xm = x, yp = y, ym = y;
        xp[i] += kStep;
        xm[i] -= kStep;
        yp[i] += kStep;
        ym[i] -= kStep;
        // dk/dx_i and dk/dy_i
        CHECK(close(B(i + 1, 0), (k->value(xp.data(), y.data()) - k->value(xm.data(), y.data())) / (2 * kStep)));
        CHECK(close(B(0, i + 1), (k->value(x.data(), yp.data()) - k->value(x.data(), ym.data())) / (2 * kStep)));
        // d2k/dx_j dy_i: difference the x-gradient column in y_i.
        const MatrixXd Bp = block_of(*k, x, yp), Bm = block_of(*k, x, ym);
        for (int j = 0; j < d; ++j) CHECK(close(B(j + 1, i + 1), (Bp(j + 1, 0) - Bm(j + 1, 0)) / (2 * kStep)));
      }
      // Hyperparameter derivatives of the value and of the whole block.
      std::vector<double> dk(static_cast<size_t>(k->num_params()));
      k->value_param_gradient(x.data(), y.data(), dk.data());
      const VectorXd theta = k->log_params();
      for (int p = 0; p < k->num_params(); ++p) {
        VectorXd tp = theta, tm = theta;
        tp[p] += kStep;
        tm[p] -= kStep;
        auto kp = k->clone(), km = k->clone();
        kp->set_log_params(tp);
        km->set_log_params(tm);
        const MatrixXd fd = (block_of(*kp, x, y) - block_of(*km, x, y)) / (2 * kStep);
        CHECK(close(dk[static_cast<size_t>(p)], fd(0, 0)));
        MatrixXd dB(d + 1, d + 1);
        k->block_param_gradient(x.data(), y.data(), p, dB);
        for (int a = 0; a <= d; ++a)
          for (int b = 0; b <= d; ++b) {
            INFO("param " << p << " entry " << a << "," << b);
            CHECK(close(dB(a, b), fd(a, b)));
          }
      }
    }
  }
}

TEST_CASE("at coincident points the gradient block is the prior gradient covariance", "[kernel]") {
  // For k = sf^2 g(s): cov(d_i f, d_j f) at x = y is -2 sf^2 g'(0) / l_i^2 delta_ij.
  std::mt19937_64 rng(7);
  for (const auto& c : all_cases()) {
    INFO(c.name << " dim " << c.dim);
    auto k = make_kernel(c, rng);
    const VectorXd x = random_point(c.dim, rng, 1.0);
    const MatrixXd B = block_of(*k, x, x);
    VectorXd xp = x;
    xp[0] += 1e-4;
    const MatrixXd Bn = block_of(*k, x, xp);  // continuity at r -> 0
    CHECK(B.allFinite());
    CHECK(B(0, 0) == Approx(k->signal_variance()));
    for (int i = 0; i < c.dim; ++i) {
      CHECK(B(i + 1, 0) == 0.0);
      CHECK(B(i + 1, i + 1) > 0);
      CHECK(std::abs(Bn(i + 1, i + 1) - B(i + 1, i + 1)) < 1e-2 * B(i + 1, i + 1));
    }
  }
}

TEST_CASE("vectorised Gram assembly and gradient contraction agree with the scalar route", "[kernel]") {
  std::mt19937_64 rng(3);
  for (const auto& c : all_cases()) {
    INFO(c.name << " dim " << c.dim << " ard " << c.ard);
    auto k = make_kernel(c, rng);
    const int n = 37, m = 11;
    MatrixXd X(c.dim, n), Y(c.dim, m);
    for (int i = 0; i < n; ++i) X.col(i) = random_point(c.dim, rng, 1.5);
    for (int j = 0; j < m; ++j) Y.col(j) = random_point(c.dim, rng, 1.5);
    MatrixXd K, S;
    k->gram(X, Y, K);
    k->gram_symmetric(X, S, true);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) CHECK(K(i, j) == Approx(k->value(X.col(i).data(), Y.col(j).data())).margin(1e-14));
      for (int j = 0; j < n; ++j) CHECK(S(i, j) == Approx(k->value(X.col(i).data(), X.col(j).data())).margin(1e-14));
    }
    MatrixXd W = MatrixXd::Random(n, n);
    W = (W + W.transpose()).eval();
    VectorXd expected = VectorXd::Zero(k->num_params());
    std::vector<double> dk(static_cast<size_t>(k->num_params()));
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        k->value_param_gradient(X.col(i).data(), X.col(j).data(), dk.data());
        for (int p = 0; p < k->num_params(); ++p) expected[p] += W(i, j) * dk[static_cast<size_t>(p)];
      }
    const VectorXd got = k->contract_param_gradient(X, W);
    for (int p = 0; p < k->num_params(); ++p) CHECK(got[p] == Approx(expected[p]).epsilon(1e-10).margin(1e-10));
  }
}

TEST_CASE("kernel errors name what was wrong", "[kernel]") {
  CHECK_THROWS_WITH(Kernel::Create("gauss", 2), Catch::Contains("--kernel") && Catch::Contains("gauss"));
  CHECK_THROWS_AS(Kernel::Create("se", 4), gpis::Error);
  auto k = Kernel::Create("se", 2);
  VectorXd lo = k->lower_bounds(), hi = k->upper_bounds();
  std::swap(lo[1], hi[1]);
  CHECK_THROWS_WITH(k->set_bounds(lo, hi), Catch::Contains("log_length_0") && Catch::Contains("below"));
  VectorXd bad = k->log_params();
  bad[0] = std::nan("");
  CHECK_THROWS_AS(k->set_log_params(bad), gpis::Error);
}
