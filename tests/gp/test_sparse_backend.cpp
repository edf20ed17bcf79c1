// The sparse (CHOLMOD) back end at the GP level: with the same compactly supported
// Wendland kernel it is exact, so mean, variance, LML and its gradient must equal the
// dense back end's to round-off (1e-9 relative; both factor the same matrix), the
// gradient must match central differences, and optimisation must reach the dense optimum.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"

using namespace gpis::gp;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

// Surface points of the unit sphere (f = 0) and points eps along the normal either
// side (f = +-eps), the layout of a scanned object's GPIS training set.
TrainingData sphere_shell(int per_layer, double eps, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> z;
  TrainingData d;
  d.dim = 3;
  d.X.resize(3, 3 * per_layer);
  d.y.resize(3 * per_layer);
  d.noise_var = VectorXd::Constant(3 * per_layer, 1e-4);
  for (int i = 0; i < per_layer; ++i) {
    Eigen::Vector3d p(z(rng), z(rng), z(rng));
    p.normalize();
    for (int layer = 0; layer < 3; ++layer) {
      const double offset = (layer - 1) * eps;
      d.X.col(3 * i + layer) = (1 + offset) * p;
      d.y[3 * i + layer] = offset;
    }
  }
  return d;
}

MatrixXd queries(int q, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.3, 1.3);
  MatrixXd Q(3, q);
  for (Index i = 0; i < Q.size(); ++i) Q.data()[i] = u(rng);
  return Q;
}

GaussianProcess make_gp(const TrainingData& d, const std::string& solver, double support, bool learn_noise) {
  GpOptions o;
  o.solver.type = solver;
  o.learn_noise = learn_noise;
  auto k = Kernel::Create("wendland2", 3);
  VectorXd theta(2);
  theta << std::log(0.3), std::log(support);
  k->set_log_params(theta);
  return GaussianProcess(std::move(k), d, o);
}

double max_rel_diff(const MatrixXd& a, const MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1e-300, b.cwiseAbs().maxCoeff());
}

}  // namespace

TEST_CASE("sparse back end equals dense with the same Wendland kernel", "[gp][sparse]") {
  const TrainingData d = sphere_shell(200, 0.05, 1);
  GaussianProcess dense = make_gp(d, "dense", 0.45, true);
  GaussianProcess sparse = make_gp(d, "sparse", 0.45, true);
  dense.fit();
  const auto& s = sparse.fit();
  INFO(s.message);
  REQUIRE(s.ok());
  CHECK(s.message.find("warning") == std::string::npos);
  const MatrixXd Q = queries(300, 2);
  const Prediction pd = dense.predict(Q, true), ps = sparse.predict(Q, true);
  CHECK(max_rel_diff(ps.mean, pd.mean) <= 1e-9);
  CHECK(max_rel_diff(ps.variance, pd.variance) <= 1e-9);
  CHECK(max_rel_diff(ps.gradient, pd.gradient) <= 1e-9);
  CHECK(max_rel_diff(ps.gradient_cov, pd.gradient_cov) <= 1e-9);
  const JointPrediction jd = dense.predict_joint(Q.leftCols(5)), js = sparse.predict_joint(Q.leftCols(5));
  CHECK(max_rel_diff(js.cov, jd.cov) <= 1e-9);
  CHECK(sparse.log_marginal_likelihood() == Approx(dense.log_marginal_likelihood()).epsilon(1e-9));
  const VectorXd gd = dense.lml_gradient(), gs = sparse.lml_gradient();
  REQUIRE(gs.size() == 3);  // log sigma_f, log support, log noise scale
  for (int p = 0; p < 3; ++p) CHECK(gs[p] == Approx(gd[p]).epsilon(1e-9));
}

TEST_CASE("sparse LML gradient agrees with central differences", "[gp][sparse]") {
  const TrainingData d = sphere_shell(150, 0.05, 3);
  GaussianProcess gp = make_gp(d, "sparse", 0.5, true);
  gp.fit();
  const VectorXd theta = gp.log_params(), g = gp.lml_gradient();
  // h = 1e-5: truncation h^2 f'''/6 and round-off eps |f| / h both far below 1e-6 relative.
  const double h = 1e-5;
  for (int p = 0; p < theta.size(); ++p) {
    VectorXd tp = theta, tm = theta;
    tp[p] += h;
    tm[p] -= h;
    gp.set_log_params(tp);
    gp.fit();
    const double fp = gp.log_marginal_likelihood();
    gp.set_log_params(tm);
    gp.fit();
    const double fm = gp.log_marginal_likelihood();
    INFO("parameter " << p);
    CHECK(g[p] == Approx((fp - fm) / (2 * h)).epsilon(1e-6).margin(1e-6));
  }
}

TEST_CASE("hyperparameter optimisation through the sparse back end reaches the dense optimum", "[gp][sparse]") {
  const TrainingData d = sphere_shell(120, 0.05, 5);
  GaussianProcess dense = make_gp(d, "dense", 0.6, false);
  GaussianProcess sparse = make_gp(d, "sparse", 0.6, false);
  sparse.fit();
  const double start = sparse.log_marginal_likelihood();
  OptimizerOptions o;
  o.threads = 1;
  const auto rd = optimize_hyperparameters(dense, o);
  const auto rs = optimize_hyperparameters(sparse, o);
  REQUIRE(rs.best >= 0);
  CHECK(rs.best_lml() > start);
  // Same objective to round-off, same L-BFGS path: same optimum.
  CHECK(rs.best_lml() == Approx(rd.best_lml()).epsilon(1e-7));
  CHECK((sparse.log_params() - dense.log_params()).cwiseAbs().maxCoeff() <= 1e-4);
}

TEST_CASE("sparse back end with gradient observations falls back to dense assembly and says so", "[gp][sparse]") {
  TrainingData d = sphere_shell(60, 0.05, 7);
  d.grad_X = d.X.leftCols(10);
  d.grad = d.X.leftCols(10);
  d.grad_noise_var = VectorXd::Constant(10, 1e-3);
  GaussianProcess dense = make_gp(d, "dense", 0.6, false);
  GaussianProcess sparse = make_gp(d, "sparse", 0.6, false);
  dense.fit();
  const auto& s = sparse.fit();
  REQUIRE(s.ok());
  CHECK_THAT(s.message, Catch::Contains("no compact support"));
  const MatrixXd Q = queries(20, 8);
  CHECK(max_rel_diff(sparse.predict(Q).mean, dense.predict(Q).mean) <= 1e-9);
  CHECK(max_rel_diff(sparse.predict(Q).variance, dense.predict(Q).variance) <= 1e-9);
  const VectorXd gd = dense.lml_gradient(), gs = sparse.lml_gradient();
  for (int p = 0; p < gd.size(); ++p) CHECK(gs[p] == Approx(gd[p]).epsilon(1e-9));
}
