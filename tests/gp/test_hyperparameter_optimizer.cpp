// Multi-start hyperparameter optimisation.
#include <catch2/catch.hpp>
#include <atomic>
#include <cmath>
#include <random>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/gp/hyperparameter_optimizer.h"

using namespace gpis::gp;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

// A 1-D problem with two LML modes (Rasmussen & Williams, Sec. 5.4.1): a fast
// oscillation explained either as signal (short length scale, small noise) or
// as noise (long length scale, large noise).
GaussianProcess bimodal_problem() {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0, 10);
  std::normal_distribution<double> e(0, 0.05);
  TrainingData d;
  d.dim = 1;
  const int n = 40;
  d.X.resize(1, n);
  d.y.resize(n);
  for (int i = 0; i < n; ++i) {
    d.X(0, i) = u(rng);
    d.y[i] = std::sin(3 * d.X(0, i)) + e(rng);
  }
  d.noise_var = VectorXd::Constant(n, 0.05 * 0.05);
  GpOptions o;
  o.mean = PriorMean::Parse("zero");
  o.learn_noise = true;
  o.noise_scale_lower = std::log(0.1);
  o.noise_scale_upper = std::log(100.0);
  auto k = Kernel::Create("se", 1);
  VectorXd lo(2), hi(2);
  lo << std::log(1e-2), std::log(1e-2);
  hi << std::log(1e2), std::log(1e3);
  k->set_bounds(lo, hi);
  return GaussianProcess(std::move(k), d, o);
}

double lml_at(GaussianProcess gp, const VectorXd& theta) {
  gp.set_log_params(theta);
  gp.fit();
  return gp.log_marginal_likelihood();
}

}  // namespace

TEST_CASE("multi-start finds the optimum that a single bad start misses", "[optimizer]") {
  // The known optimum, by an independent route: the best point of a coarse grid
  // over the whole box, refined by one local run from there.
  GaussianProcess gp = bimodal_problem();
  const VectorXd lo = gp.lower_bounds(), hi = gp.upper_bounds();
  double grid_best = -INFINITY;
  VectorXd grid_theta;
  const int G = 12;
  for (int a = 0; a < G; ++a)
    for (int b = 0; b < G; ++b)
      for (int c = 0; c < G; ++c) {
        VectorXd t(3);
        t << lo[0] + (a + 0.5) / G * (hi[0] - lo[0]), lo[1] + (b + 0.5) / G * (hi[1] - lo[1]),
            lo[2] + (c + 0.5) / G * (hi[2] - lo[2]);
        const double l = lml_at(gp, t);
        if (l > grid_best) {
          grid_best = l;
          grid_theta = t;
        }
      }
  GaussianProcess reference = bimodal_problem();
  reference.set_log_params(grid_theta);
  OptimizerOptions one;
  one.restarts = 0;
  const double known = optimize_hyperparameters(reference, one).best_lml();
  REQUIRE(known >= grid_best);
  // The optimum explains the oscillation as signal: length scale well below 1.
  CHECK(std::exp(reference.log_params()[1]) < 1.0);

  // A single start at a long length scale and large noise stays in the other mode.
  GaussianProcess single = bimodal_problem();
  VectorXd bad(3);
  bad << std::log(0.1), std::log(200.0), std::log(15.0);
  single.set_log_params(bad);
  const auto single_report = optimize_hyperparameters(single, one);
  CHECK(single_report.best_lml() < known - 5.0);

  // The same bad start plus random restarts reaches the known optimum.
  GaussianProcess multi = bimodal_problem();
  multi.set_log_params(bad);
  OptimizerOptions many;
  many.restarts = 12;
  many.seed = 3;
  const auto report = optimize_hyperparameters(multi, many);
  CHECK(report.starts.size() == 13);
  CHECK(report.best_lml() == Approx(known).margin(1e-4));
  CHECK(multi.log_marginal_likelihood() == Approx(report.best_lml()).margin(1e-9));
  for (const auto& s : report.starts) {
    CHECK(s.evaluations > 0);
    CHECK(!s.status.empty());
    CHECK(s.initial.size() == 3);
  }
}

TEST_CASE("the optimiser is deterministic for a seed and across thread counts", "[optimizer]") {
  OptimizerOptions o;
  o.restarts = 5;
  o.seed = 17;
  std::vector<VectorXd> finals;
  for (int threads : {1, 2, 1}) {
    GaussianProcess gp = bimodal_problem();
    o.threads = threads;
    const auto report = optimize_hyperparameters(gp, o);
    finals.push_back(gp.log_params());
    CHECK(report.best >= 0);
  }
  CHECK(finals[0] == finals[1]);
  CHECK(finals[0] == finals[2]);
}

TEST_CASE("optimiser rejects bad options", "[optimizer]") {
  GaussianProcess gp = bimodal_problem();
  OptimizerOptions o;
  o.local_algorithm = "LD_NOPE";
  CHECK_THROWS_WITH(optimize_hyperparameters(gp, o), Catch::Contains("LD_NOPE"));
  o = OptimizerOptions{};
  o.restarts = -1;
  CHECK_THROWS_WITH(optimize_hyperparameters(gp, o), Catch::Contains("--restarts"));
}

TEST_CASE("a cancelled optimisation throws Cancelled and leaves the GP as it was", "[optimizer]") {
  GaussianProcess gp = bimodal_problem();
  gp.fit();
  const VectorXd before = gp.log_params();
  const double lml = gp.log_marginal_likelihood();
  OptimizerOptions o;
  o.restarts = 3;
  std::atomic<int> polls{0};
  o.cancelled = [&polls] { return ++polls > 5; };  // stops after a few evaluations
  CHECK_THROWS_AS(optimize_hyperparameters(gp, o), gpis::Cancelled);
  CHECK(gp.log_params() == before);
  CHECK(gp.fitted());
  CHECK(gp.log_marginal_likelihood() == lml);
  o.cancelled = [] { return false; };  // a hook that never fires changes nothing
  GaussianProcess a = bimodal_problem(), b = bimodal_problem();
  optimize_hyperparameters(a, o);
  o.cancelled = nullptr;
  optimize_hyperparameters(b, o);
  CHECK(a.log_params() == b.log_params());
}
