// One GP, every back end: dense, cg, sor (m = n), sod (m = n) on the same data.
// Tolerances: cg solves to relative residual 1e-10; with cond(A) <~ 1e5 here the
// weights are good to ~1e-5 relative, so mean and variance are compared at 1e-5.
// sor (DTC/FITC) and sod with the subset = all data are the exact GP up to the
// round-off of K_uu^{-1} (cond ~1e4 at l = 0.25): compared at 1e-7.
#include <catch2/catch.hpp>
#include <omp.h>

#include <cmath>
#include <limits>
#include <random>

#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/solvers/blas_threads.h"

using namespace gpis::gp;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
TrainingData circle_data(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-2, 2), s(0.02, 0.08);
  std::normal_distribution<double> z;
  TrainingData d;
  d.dim = 2;
  d.X.resize(2, n);
  d.y.resize(n);
  d.noise_var.resize(n);
  for (int i = 0; i < n; ++i) {
    d.X(0, i) = u(rng), d.X(1, i) = u(rng);
    const double sigma = s(rng);
    d.y[i] = d.X.col(i).norm() - 1 + sigma * z(rng);
    d.noise_var[i] = sigma * sigma;
  }
  return d;
}

GaussianProcess make_gp(const std::string& solver, int n, double log_l, std::function<void(GpOptions&)> tweak = {}) {
  GpOptions o;
  o.learn_noise = true;
  o.solver.type = solver;
  o.solver.inducing = n;
  o.solver.tolerance = 1e-10;
  o.solver.probe_vectors = 32;
  if (tweak) tweak(o);
  auto k = Kernel::Create("se", 2, false);
  k->set_log_params((VectorXd(2) << 0.0, log_l).finished());
  return GaussianProcess(std::move(k), circle_data(n, 21), o);
}

MatrixXd queries() {
  MatrixXd Q(2, 6);
  Q << -1.5, -0.4, 0.0, 0.8, 1.7, 2.5, 0.3, -1.1, 0.0, 0.9, -1.6, 2.5;
  return Q;
}
}  // namespace

TEST_CASE("dense, cg, sor (m = n) and sod (m = n) give the same posterior", "[gp][backends]") {
  const int n = 120;
  GaussianProcess dense = make_gp("dense", n, std::log(0.25));
  dense.fit();
  const Prediction ref = dense.predict(queries(), true);
  for (const auto& [name, tol] : std::vector<std::pair<std::string, double>>{
           {"cg", 1e-5}, {"sor", 1e-7}, {"sod", 1e-7}}) {
    INFO("back end " << name);
    GaussianProcess gp = make_gp(name, n, std::log(0.25));
    const auto summary = gp.fit();
    REQUIRE(summary.ok());
    const Prediction p = gp.predict(queries(), true);
    CHECK((p.mean - ref.mean).norm() <= tol * ref.mean.norm());
    CHECK((p.variance - ref.variance).norm() <= tol * ref.variance.norm());
    CHECK((p.gradient - ref.gradient).norm() <= tol * ref.gradient.norm());
    const JointPrediction j = gp.predict_joint(queries(), true), jr = dense.predict_joint(queries(), true);
    CHECK((j.cov - jr.cov).norm() <= tol * jr.cov.norm());
    if (name != "cg") {  // exact models: the LML and its gradient agree too
      CHECK(gp.log_marginal_likelihood() == Approx(dense.log_marginal_likelihood()).epsilon(1e-7));
      CHECK((gp.lml_gradient() - dense.lml_gradient()).norm() <= 1e-6 * dense.lml_gradient().norm());
    }
  }
}

TEST_CASE("cg's stochastic LML through the GP agrees with dense within 4 standard errors", "[gp][backends]") {
  GaussianProcess dense = make_gp("dense", 150, std::log(0.5));
  dense.fit();
  GaussianProcess cg = make_gp("cg", 150, std::log(0.5));
  cg.fit();
  const auto est = cg.lml_estimate(true);
  const double exact = dense.log_marginal_likelihood();
  const VectorXd g = dense.lml_gradient();
  CHECK(std::abs(est.value - exact) <= 4 * est.standard_error);
  for (Index p = 0; p < g.size(); ++p) CHECK(std::abs(est.gradient[p] - g[p]) <= 4 * est.gradient_standard_error[p]);
}

TEST_CASE("sor and fitc LML gradients through the GP (noise learned) match finite differences", "[gp][backends]") {
  for (const std::string variance : {"dtc", "fitc"}) {
    auto tweak = [&](GpOptions& o) {
      o.solver.inducing = 25;
      o.solver.selection = "random";
      o.solver.variance = variance;
    };
    GaussianProcess gp = make_gp("sor", 100, std::log(0.6), tweak);
    gp.fit();
    const VectorXd g = gp.lml_gradient(), theta = gp.log_params();
    const double h = 1e-5;  // central differences: error ~h^2 + eps/h ~ 1e-9 relative
    for (Index p = 0; p < theta.size(); ++p) {
      VectorXd tp = theta, tm = theta;
      tp[p] += h;
      tm[p] -= h;
      gp.set_log_params(tp);
      gp.fit();
      const double lp = gp.log_marginal_likelihood();
      gp.set_log_params(tm);
      gp.fit();
      const double lm = gp.log_marginal_likelihood();
      INFO(variance << " parameter " << p);
      CHECK(g[p] == Approx((lp - lm) / (2 * h)).epsilon(1e-6).margin(1e-6));
    }
  }
}

TEST_CASE("the sor LML gradient does not depend on the OpenMP thread count", "[gp][backends]") {
  // Its kernel-gradient contraction once summed per-thread partials in arrival order (an omp
  // critical section), so the gradient changed in the last bits from run to run and the
  // optimiser then took different paths (gpis grasp --solver sor --selection greedy gave
  // expected qualities from 0.14 to 0.37 for the same seed). Now the sums are per column,
  // added in order: bitwise the same for 1 and 2 threads (BLAS held at 1 thread).
  const gpis::solvers::BlasThreads serial_blas(1);
  const int saved = omp_get_max_threads();
  auto tweak = [](GpOptions& o) {
    o.solver.inducing = 40;
    o.solver.selection = "greedy";
  };
  GaussianProcess gp = make_gp("sor", 300, std::log(0.6), tweak);
  gp.fit();
  omp_set_num_threads(1);
  const VectorXd one = gp.lml_gradient();
  omp_set_num_threads(2);
  const VectorXd two = gp.lml_gradient();
  const VectorXd again = gp.lml_gradient();
  omp_set_num_threads(saved);
  REQUIRE(one.allFinite());
  CHECK(one == two);
  CHECK(two == again);
}

TEST_CASE("the sor fit, LML, gradient and posterior do not depend on the thread count at the bundled circle's size", "[gp][backends]") {
  // 625 observations, m = 60 greedy (gpis grasp --object circle --solver sor --inducing 60
  // --selection greedy): large enough that Eigen would split its products over OpenMP threads,
  // with a blocking chosen by the thread count (0.2365 vs 0.2809 expected quality in Release for
  // 2 and 1 threads, before EIGEN_DONT_PARALLELIZE). BLAS at its default threads: its results do
  // not depend on them.
  const int saved = omp_get_max_threads();
  auto tweak = [](GpOptions& o) {
    o.solver.inducing = 60;
    o.solver.selection = "greedy";
  };
  struct Result {
    double lml;
    VectorXd gradient, mean, variance;
  };
  auto run = [&](int threads) {
    omp_set_num_threads(threads);
    GaussianProcess gp = make_gp("sor", 625, std::log(0.4), tweak);
    gp.fit();
    const Prediction p = gp.predict(queries());
    return Result{gp.log_marginal_likelihood(), gp.lml_gradient(), p.mean, p.variance};
  };
  const Result one = run(1), two = run(2);
  omp_set_num_threads(saved);
  REQUIRE(one.gradient.allFinite());
  CHECK(one.lml == two.lml);
  CHECK(one.gradient == two.gradient);
  CHECK(one.mean == two.mean);
  CHECK(one.variance == two.variance);
}

// KNOWN OPEN: cg stops at a lower optimum than dense (120.293 vs 120.301 on this data)
// although its estimate is exact here (rank-100 preconditioner on n = 100): NLopt's
// L-BFGS ends with "nlopt failure" after ~51 evaluations, most likely because the
// optimiser's ftol_rel = 1e-10 is below what a CG solve at tolerance 1e-10 keeps
// consistent between value and gradient. Open; the case may fail without failing the run.
TEST_CASE("hyperparameter optimisation runs through cg and sor", "[gp][backends]") {
  OptimizerOptions oo;
  oo.threads = 1;
  oo.max_evaluations = 200;
  GaussianProcess dense = make_gp("dense", 100, std::log(0.5));
  optimize_hyperparameters(dense, oo);
  const double best = dense.log_marginal_likelihood();
  GaussianProcess cg = make_gp("cg", 100, std::log(0.5));
  const auto report = optimize_hyperparameters(cg, oo);
  REQUIRE(report.best >= 0);
  INFO("cg start: " << report.starts[0].status << " after " << report.starts[0].evaluations << " evaluations; summary "
                    << cg.summary().message);
  // cg maximises its own estimate L^ = L + e(theta); the argument that the optimum is
  // right has two checkable parts: (1) L^(theta_cg) >= L^(theta_dense), i.e. the search
  // through cg's LML and gradient did its job; (2) |e| <= 4 SE at both points. Together
  // L(theta_cg) >= L(theta_dense) - slack - 4 SE_cg - 4 SE_dense, where slack (1e-6
  // relative) is how close the local optimiser is asked to get in (1).
  const auto at_cg = cg.lml_estimate(false);
  GaussianProcess cg_at_dense = make_gp("cg", 100, std::log(0.5));
  cg_at_dense.set_log_params(dense.log_params());
  cg_at_dense.fit();
  const auto at_dense = cg_at_dense.lml_estimate(false);
  GaussianProcess check = make_gp("dense", 100, std::log(0.5));
  check.set_log_params(cg.log_params());
  check.fit();
  INFO("cg optimum: estimate " << at_cg.value << " +- " << at_cg.standard_error << ", exact "
                               << check.log_marginal_likelihood() << "; dense optimum: estimate " << at_dense.value
                               << " +- " << at_dense.standard_error << ", exact " << best);
  CHECK(at_cg.value >= at_dense.value - 1e-6 * std::abs(at_dense.value));
  CHECK(std::abs(at_cg.value - check.log_marginal_likelihood()) <= 4 * at_cg.standard_error);
  CHECK(std::abs(at_dense.value - best) <= 4 * at_dense.standard_error);
  // The consequence of (1) and (2), with the same optimiser slack as (1).
  CHECK(check.log_marginal_likelihood() >=
        best - 1e-6 * std::abs(at_dense.value) - 4 * (at_cg.standard_error + at_dense.standard_error));
  GaussianProcess sor = make_gp("sor", 100, std::log(0.5), [](GpOptions& o) { o.solver.inducing = 40; });
  const double before = (sor.fit(), sor.log_marginal_likelihood());
  optimize_hyperparameters(sor, oo);
  CHECK(sor.log_marginal_likelihood() >= before);
}

TEST_CASE("a subset larger than the data is refused by the GP", "[gp][backends]") {
  GaussianProcess gp = make_gp("sor", 30, std::log(0.5), [](GpOptions& o) { o.solver.inducing = 31; });
  CHECK_THROWS_WITH(gp.fit(), Catch::Contains("--inducing") && Catch::Contains("n = 30"));
  GaussianProcess sod = make_gp("sod", 30, std::log(0.5), [](GpOptions& o) { o.solver.inducing = 0; });
  CHECK_THROWS_AS(sod.fit(), gpis::Error);
}

namespace {
// The two means are sums of k(x_i, q) alpha_i in different orders (or without the
// zero terms): each is within n eps sum_i |k(x_i, q) alpha_i| of the exact sum.
void check_same_mean(const GaussianProcess& gp, const MatrixXd& Q) {
  const VectorXd fast = gp.predict_mean(Q), full = gp.predict(Q, false).mean;
  const MatrixXd C = gp.cross_covariance(Q, false);
  const VectorXd bound = 2.0 * static_cast<double>(C.rows()) * std::numeric_limits<double>::epsilon() *
                         (C.cwiseAbs().transpose() * gp.alpha().cwiseAbs());
  for (Index i = 0; i < Q.cols(); ++i) CHECK(std::abs(fast[i] - full[i]) <= bound[i]);
}
}  // namespace

TEST_CASE("predict_mean equals the mean of predict() on every back end, m < n and compact kernels", "[gp][backends]") {
  // predict_mean reads only the observations with a weight (sor, sod: the m chosen
  // points) and, for a compact kernel, a sparse cross covariance; predict() builds the
  // full dense one. Same posterior mean up to summation order.
  const int n = 300;
  MatrixXd Q(2, 400);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-2.2, 2.2);
  for (Index i = 0; i < Q.size(); ++i) Q.data()[i] = u(rng);
  for (const std::string name : {"dense", "cg", "sor", "sod"}) {
    INFO("back end " << name);
    GaussianProcess gp = make_gp(name, n, std::log(0.25), [](GpOptions& o) { o.solver.inducing = 80; });
    REQUIRE(gp.fit().termination != gpis::solvers::TerminationType::FAILURE);
    check_same_mean(gp, Q);
  }
  for (const std::string name : {"dense", "sparse"}) {
    INFO("wendland2, back end " << name);
    GpOptions o;
    o.solver.type = name;
    auto k = Kernel::Create("wendland2", 2);
    k->set_log_params((VectorXd(2) << 0.0, std::log(0.6)).finished());
    GaussianProcess gp(std::move(k), circle_data(n, 21), o);
    REQUIRE(gp.fit().ok());
    check_same_mean(gp, Q);
  }
}

TEST_CASE("add_observations gives the posterior of a refit on every back end", "[gp][backends]") {
  // sparse borders its factor (exact: same posterior to round-off); the others refit
  // through the interface's default. Then a second batch, and a failed batch that
  // leaves the model as it was.
  const int n = 240, k = 30;
  const TrainingData all = circle_data(n + 2 * k, 33);
  auto first = [&](int count) {
    TrainingData d;
    d.dim = 2;
    d.X = all.X.leftCols(count);
    d.y = all.y.head(count);
    d.noise_var = all.noise_var.head(count);
    return d;
  };
  MatrixXd Q(2, 50);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-2.2, 2.2);
  for (Index i = 0; i < Q.size(); ++i) Q.data()[i] = u(rng);
  for (const std::string name : {"sparse", "dense", "cg"}) {
    INFO("back end " << name);
    GpOptions o;
    o.solver.type = name;
    o.solver.tolerance = 1e-12;
    auto kernel = [] {
      auto kw = Kernel::Create("wendland2", 2);
      kw->set_log_params((VectorXd(2) << 0.0, std::log(0.6)).finished());
      return kw;
    };
    GaussianProcess updated(kernel(), first(n), o), refit(kernel(), first(n + 2 * k), o);
    REQUIRE(updated.fit().ok());
    REQUIRE(refit.fit().ok());
    // A prediction first: the model's k-d tree of the first n observations must not outlive them.
    const VectorXd early = updated.predict_mean(Q);
    CHECK(early.allFinite());
    for (int batch = 0; batch < 2; ++batch) {
      const Index at = n + batch * k;
      const auto s = updated.add_observations(all.X.middleCols(at, k), all.y.segment(at, k), all.noise_var.segment(at, k));
      INFO(s.message);
      REQUIRE(s.ok());
      CHECK_THAT(s.message, Catch::Contains(name == "sparse" ? "bordered update" : "refitted"));
    }
    CHECK(updated.data().num_values() == n + 2 * k);
    const Prediction a = updated.predict(Q), b = refit.predict(Q);
    CHECK((a.mean - b.mean).cwiseAbs().maxCoeff() <= 1e-9 * (1 + b.mean.cwiseAbs().maxCoeff()));
    CHECK((a.variance - b.variance).cwiseAbs().maxCoeff() <= 1e-9 * b.variance.cwiseAbs().maxCoeff());
    CHECK(updated.log_marginal_likelihood() == Approx(refit.log_marginal_likelihood()).epsilon(1e-10));

    // A point with a non-finite value is refused and changes nothing.
    const VectorXd before = updated.predict_mean(Q);
    MatrixXd bad = all.X.leftCols(1);
    CHECK_THROWS_AS(updated.add_observations(bad, VectorXd::Constant(1, std::nan("")), VectorXd::Constant(1, 0.01)),
                    gpis::Error);
    CHECK(updated.data().num_values() == n + 2 * k);
    CHECK(updated.predict_mean(Q) == before);
  }
}
