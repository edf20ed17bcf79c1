// Observation bins (observation_bins.h): the merged rows by hand, surface zeros kept apart, and
// the exact identity for coincident points (the same posterior on the dense and sparse paths).
#include <catch2/catch.hpp>
#include <cmath>

#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/observation_bins.h"

using namespace gpis::gp;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

TEST_CASE("observation bins: inverse-variance means per cell, surface zeros apart, gradients kept", "[gp][bins]") {
  TrainingData d;
  d.dim = 2;
  d.X.resize(2, 5);
  d.y.resize(5);
  d.noise_var.resize(5);
  d.X << 0.1, 0.3, 0.2, 1.5, 0.25,  //
      0.1, 0.2, 0.3, 0.5, 0.25;
  d.y << 1.0, 2.0, 0.0, -1.0, 0.0;
  d.noise_var << 1.0, 0.5, 0.2, 0.3, 0.2;
  d.grad_X = MatrixXd::Constant(2, 1, 0.7);
  d.grad = MatrixXd::Constant(2, 1, 1.0);
  d.grad_noise_var = VectorXd::Constant(1, 0.01);
  const auto b = bin_observations(d, 1.0);
  REQUIRE(b.before == 5);
  REQUIRE(b.data.num_values() == 3);  // cell (0,0) values, cell (0,0) surface, cell (1,0)
  CHECK(b.largest == 2);
  // The first cell in the given order: points 0 and 1, weights 1 and 2.
  CHECK(b.data.X(0, 0) == Approx((0.1 + 2 * 0.3) / 3).epsilon(1e-15));
  CHECK(b.data.X(1, 0) == Approx((0.1 + 2 * 0.2) / 3).epsilon(1e-15));
  CHECK(b.data.y[0] == Approx((1.0 + 2 * 2.0) / 3).epsilon(1e-15));
  CHECK(b.data.noise_var[0] == Approx(1.0 / 3).epsilon(1e-15));
  // The surface samples of that cell (points 2 and 4): y stays exactly 0.
  CHECK(b.data.y[1] == 0.0);
  CHECK(b.data.X(0, 1) == Approx(0.225).epsilon(1e-15));
  CHECK(b.data.noise_var[1] == Approx(0.1).epsilon(1e-15));
  CHECK(b.data.y[2] == -1.0);
  CHECK(b.data.noise_var[2] == 0.3);
  CHECK(b.data.grad_X == d.grad_X);
  CHECK(b.data.grad == d.grad);
  CHECK_NOTHROW(b.data.validate("bins"));
  CHECK_THROWS_AS(bin_observations(d, 0.0), gpis::Error);
  CHECK_THROWS_AS(bin_observations(d, std::nan("")), gpis::Error);
}

TEST_CASE("observation bins: coincident points give the same posterior as their merged row", "[gp][bins]") {
  // 60 distinct points in the unit square, each observed 1 to 4 times with its own noise and value.
  TrainingData d;
  d.dim = 2;
  std::vector<Eigen::Vector2d> x;
  std::vector<double> y, v;
  for (int i = 0; i < 60; ++i) {
    const Eigen::Vector2d p(0.05 + 0.1 * (i % 10), 0.05 + 0.15 * (i / 10));
    for (int c = 0; c <= i % 4; ++c) {
      x.push_back(p);
      y.push_back(i % 7 == 0 ? 0.0 : std::sin(3 * p[0]) + p[1] - 0.5 + 0.01 * c);  // some surface samples
      v.push_back(1e-3 * (1 + c + i % 3));
    }
  }
  const Index n = static_cast<Index>(x.size());
  d.X.resize(2, n);
  d.y.resize(n);
  d.noise_var.resize(n);
  for (Index i = 0; i < n; ++i) {
    d.X.col(i) = x[static_cast<std::size_t>(i)];
    d.y[i] = y[static_cast<std::size_t>(i)];
    d.noise_var[i] = v[static_cast<std::size_t>(i)];
  }
  const auto b = bin_observations(d, 0.05);  // one cell per distinct point (they are 0.1 apart)
  REQUIRE(b.data.num_values() == 60);
  MatrixXd Q(2, 25);
  for (int i = 0; i < 25; ++i) Q.col(i) << 0.02 + 0.04 * i, 0.9 - 0.035 * i;
  for (const std::string solver : {"dense", "sparse"}) {
    INFO(solver);
    GpOptions o;
    o.solver.type = solver;
    o.mean = PriorMean::Parse("0.25");  // not "max": the largest value given is not the largest merged
    auto k = Kernel::Create(solver == "dense" ? "se" : "wendland2", 2);
    VectorXd theta = k->log_params();
    theta[1] = std::log(solver == "dense" ? 0.2 : 0.4 / k->scaled_support());
    k->set_log_params(theta);
    GaussianProcess raw(k->clone(), d, o), merged(k->clone(), b.data, o);
    raw.fit();
    merged.fit();
    const auto a = raw.predict(Q, true), m = merged.predict(Q, true);
    CHECK((a.mean - m.mean).cwiseAbs().maxCoeff() <= 1e-10);
    CHECK((a.variance - m.variance).cwiseAbs().maxCoeff() <= 1e-10);
    CHECK((a.gradient - m.gradient).cwiseAbs().maxCoeff() <= 1e-9);
  }
}
