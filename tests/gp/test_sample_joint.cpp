// Shared posterior shapes (GaussianProcess::sample_joint): the draws' mean and covariance against
// predict_joint's closed form (eqs. 3-4) on both exact back ends, the same draws on any thread
// count, and the models it refuses.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <string>

#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"

using namespace gpis::gp;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace sample_joint_test {

// The sphere of radius 0.3 about the cube's centre, 400 uniform points in the unit cube (noise
// variance 1e-4), fitted at sigma_f = 0.5, support (or length) 0.45.
GaussianProcess sphere_model(const std::string& kernel, const std::string& solver) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  TrainingData d;
  d.dim = 3;
  d.X.resize(3, 400);
  for (Index i = 0; i < d.X.size(); ++i) d.X.data()[i] = u(rng);
  d.y = (d.X.colwise() - Eigen::Vector3d::Constant(0.5)).colwise().norm().transpose().array() - 0.3;
  d.noise_var = VectorXd::Constant(d.X.cols(), 1e-4);
  GpOptions options;
  options.solver.type = solver;
  GaussianProcess g(Kernel::Create(kernel, 3), d, options);
  VectorXd theta = g.log_params();
  theta[0] = std::log(0.5);
  for (Index p = 1; p < theta.size(); ++p) theta[p] = std::log(0.45);
  g.set_log_params(theta);
  g.fit();
  return g;
}

// Two crossing lines of 5 points near the surface (along x and along y):
// the first 4 points with values only, the other 6 with gradients.
MatrixXd two_lines() {
  MatrixXd Q(3, 10);
  for (int k = 0; k < 5; ++k) {
    Q.col(k) = Eigen::Vector3d(0.12 + 0.03 * k, 0.5, 0.5);
    Q.col(5 + k) = Eigen::Vector3d(0.22, 0.36 + 0.03 * k, 0.5);
  }
  return Q;
}

}  // namespace sample_joint_test

TEST_CASE("shared shapes: the draws have predict_joint's mean and covariance", "[sample_joint]") {
  using namespace sample_joint_test;
  const std::string solver = GENERATE(std::string("sparse"), std::string("dense"));
  INFO("back end " << solver);
  const GaussianProcess g = sphere_model("wendland4", solver);
  REQUIRE(g.samples_jointly());
  const MatrixXd Q = two_lines();
  const Index from = 4, S = 20000;
  const JointSamples js = g.sample_joint(Q, from, S, 3);
  const JointPrediction exact = g.predict_joint(Q, from);
  const Index m = exact.mean.size();
  REQUIRE(js.values.rows() == m);
  REQUIRE(js.values.cols() == S);
  CHECK(js.prior_size == 400 + m);
  CHECK(js.jitter >= 0.0);
  CHECK(js.jitter <= 1e-6);
  // Tolerances from the sample size: 5 standard errors of the sample mean and of each sample
  // covariance entry (Var of a product of two Gaussians' deviations: S_aa S_bb + S_ab^2).
  const VectorXd mean = js.values.rowwise().mean();
  const MatrixXd centred = js.values.colwise() - mean;
  const MatrixXd cov = centred * centred.transpose() / static_cast<double>(S - 1);
  int mean_out = 0, cov_out = 0;
  double worst = 0.0;
  for (Index a = 0; a < m; ++a) {
    mean_out += std::abs(mean[a] - exact.mean[a]) > 5.0 * std::sqrt(exact.cov(a, a) / S);
    for (Index b = 0; b < m; ++b) {
      const double se = std::sqrt((exact.cov(a, a) * exact.cov(b, b) + exact.cov(a, b) * exact.cov(a, b)) / S);
      const double z = std::abs(cov(a, b) - exact.cov(a, b)) / se;
      worst = std::max(worst, z);
      cov_out += z > 5.0;
    }
  }
  INFO("largest covariance deviation " << worst << " standard errors");
  CHECK(mean_out == 0);
  CHECK(cov_out == 0);
  // The lines are correlated with each other (the shapes are shared, not drawn line by line).
  CHECK(std::abs(exact.cov(2, 7)) > 0.1 * std::sqrt(exact.cov(2, 2) * exact.cov(7, 7)));
}

TEST_CASE("shared shapes: the same draws on one thread and on two", "[sample_joint]") {
  using namespace sample_joint_test;
  const GaussianProcess g = sphere_model("wendland4", "sparse");
  const MatrixXd Q = two_lines();
  JointSampleOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const JointSamples a = g.sample_joint(Q, 4, 300, 9, one), b = g.sample_joint(Q, 4, 300, 9, two);
  CHECK(a.values == b.values);
  CHECK((a.values - g.sample_joint(Q, 4, 300, 10, one).values).cwiseAbs().maxCoeff() > 0.0);  // the seed matters
}

TEST_CASE("shared shapes: the models and arguments it refuses", "[sample_joint]") {
  using namespace sample_joint_test;
  const GaussianProcess se = sphere_model("se", "dense");
  std::string why;
  CHECK_FALSE(se.samples_jointly(&why));
  CHECK_THAT(why, Catch::Contains("no compact support"));
  CHECK_THROWS_WITH(se.sample_joint(two_lines(), 0, 10, 1), Catch::Contains("shared posterior shapes: kernel se has no compact support"));
  const GaussianProcess cg = sphere_model("wendland4", "cg");
  CHECK_THROWS_WITH(cg.sample_joint(two_lines(), 0, 10, 1), Catch::Contains("does not solve A exactly"));
  const GaussianProcess g = sphere_model("wendland4", "sparse");
  CHECK_THROWS_WITH(g.sample_joint(two_lines(), 0, 0, 1), Catch::Contains("samples must be >= 1"));
  CHECK_THROWS_WITH(g.sample_joint(two_lines(), 11, 10, 1), Catch::Contains("gradients_from"));
  MatrixXd bad = two_lines();
  bad(1, 3) = std::nan("");
  CHECK_THROWS_WITH(g.sample_joint(bad, 0, 10, 1), Catch::Contains("not finite"));
  JointSampleOptions none;
  none.jitters.clear();
  CHECK_THROWS_WITH(g.sample_joint(two_lines(), 0, 10, 1, none), Catch::Contains("no jitter"));
}
