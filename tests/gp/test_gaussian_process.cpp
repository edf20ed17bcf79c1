// GP posterior, likelihood and gradients against independent computations.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <utility>

#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"

using namespace gpis::gp;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

TrainingData circle_data(int n, int m_grad, std::mt19937_64& rng, int dim = 2) {
  // Noisy samples of the signed distance to a unit circle/sphere, f = |x| - 1.
  std::uniform_real_distribution<double> u(-2, 2), nz(0.01, 0.05);
  TrainingData d;
  d.dim = dim;
  d.X.resize(dim, n);
  d.y.resize(n);
  d.noise_var.resize(n);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < dim; ++k) d.X(k, i) = u(rng);
    d.y[i] = d.X.col(i).norm() - 1;
    d.noise_var[i] = nz(rng) * nz(rng);
  }
  d.grad_X.resize(dim, m_grad);
  d.grad.resize(dim, m_grad);
  d.grad_noise_var.resize(m_grad);
  for (int a = 0; a < m_grad; ++a) {
    VectorXd p(dim);
    for (int k = 0; k < dim; ++k) p[k] = u(rng);
    p.normalize();
    for (int k = 0; k < dim; ++k) {  // element-wise: GCC 12 warns falsely on the 1-D column copy
      d.grad_X(k, a) = p[k];
      d.grad(k, a) = p[k];  // the SDF gradient on the circle is the outward normal
    }
    d.grad_noise_var[a] = 0.01;
  }
  return d;
}

// The prediction-path tests' 3-D kernel (wendland4 with a support of 1.5, se as created) and
// their back end's options (sor with 60 inducing points).
std::unique_ptr<Kernel> path_kernel_3d(const std::string& name) {
  auto k = Kernel::Create(name, 3);
  if (name == "wendland4") k->set_log_params((VectorXd(2) << 0.0, std::log(1.5)).finished());
  return k;
}
GpOptions path_options(const std::string& solver) {
  GpOptions o;
  o.solver.type = solver;
  o.solver.inducing = 60;
  return o;
}

// Covariance between observation types (type 0 value, 1+i derivative) by the kernel's block.
double cov(const Kernel& k, const VectorXd& x, int tx, const VectorXd& y, int ty) {
  MatrixXd B(k.dim() + 1, k.dim() + 1);
  k.block(x.data(), y.data(), B);
  return B(tx, ty);
}

struct Obs {
  VectorXd x;
  int type;
};
std::vector<Obs> observations(const TrainingData& d) {
  std::vector<Obs> o;
  for (int i = 0; i < d.X.cols(); ++i) o.push_back({d.X.col(i), 0});
  for (int a = 0; a < d.grad_X.cols(); ++a)
    for (int i = 0; i < d.dim; ++i) o.push_back({d.grad_X.col(a), 1 + i});
  return o;
}

// The independent route: explicit matrices, Eigen's full-pivot LU.
struct Direct {
  MatrixXd A;  // K + Sigma
  VectorXd r;  // y - m
  Direct(const GaussianProcess& gp) {
    const auto& d = gp.data();
    const auto obs = observations(d);
    const int N = static_cast<int>(obs.size());
    A.resize(N, N);
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) A(i, j) = cov(gp.kernel(), obs[i].x, obs[i].type, obs[j].x, obs[j].type);
    const double s2 = gp.noise_scale() * gp.noise_scale();
    for (int i = 0; i < d.X.cols(); ++i) A(i, i) += s2 * d.noise_var[i];
    for (int a = 0; a < d.grad_X.cols(); ++a)
      for (int i = 0; i < d.dim; ++i) A(d.X.cols() + a * d.dim + i, d.X.cols() + a * d.dim + i) += s2 * d.grad_noise_var[a];
    r = d.observation_vector();
    r.head(d.X.cols()).array() -= gp.prior_mean();
  }
  double lml() const {
    Eigen::FullPivLU<MatrixXd> lu(A);
    double logdet = 0;
    const MatrixXd U = lu.matrixLU();
    for (int i = 0; i < U.rows(); ++i) logdet += std::log(std::abs(U(i, i)));
    return -0.5 * r.dot(lu.solve(r)) - 0.5 * logdet - 0.5 * r.size() * std::log(2 * M_PI);
  }
};

bool rel_close(double a, double b, double tol) { return std::abs(a - b) <= tol * std::max(1.0, std::abs(b)); }

}  // namespace

TEST_CASE("1-D GP with one observation matches its closed form", "[gp]") {
  // One observation y0 at x0 with noise s2: mean(x) = m + k(x,x0) (y0 - m) / (sf2 + s2),
  // var(x) = sf2 - k(x,x0)^2 / (sf2 + s2), LML = -r^2/(2v) - log(v)/2 - log(2 pi)/2, v = sf2 + s2.
  TrainingData d;
  d.dim = 1;
  d.X = MatrixXd::Constant(1, 1, 0.3);
  d.y = VectorXd::Constant(1, 0.8);
  d.noise_var = VectorXd::Constant(1, 0.04);
  GpOptions o;
  o.mean = PriorMean::Parse("0.25");
  // A bad text names who asked (a flag or an argument), "prior mean" by default.
  CHECK_THROWS_WITH(PriorMean::Parse("high"), "prior mean: expected 'zero', 'max' or a finite number (got 'high')");
  CHECK_THROWS_WITH(PriorMean::Parse("nan", "--mean"), "--mean: expected 'zero', 'max' or a finite number (got 'nan')");
  auto k = Kernel::Create("se", 1);
  VectorXd theta(2);
  theta << std::log(1.5), std::log(0.4);
  k->set_log_params(theta);
  GaussianProcess gp(std::move(k), d, o);
  gp.fit();
  const double sf2 = 2.25, l = 0.4, v = sf2 + 0.04, r = 0.8 - 0.25;
  MatrixXd Q(1, 3);
  Q << -0.5, 0.3, 1.1;
  const auto p = gp.predict(Q, true);
  for (int t = 0; t < 3; ++t) {
    const double dx = Q(0, t) - 0.3, kx = sf2 * std::exp(-0.5 * dx * dx / (l * l));
    const double dkx = -dx / (l * l) * kx;  // d k(x, x0) / dx
    CHECK(p.mean[t] == Approx(0.25 + kx * r / v).epsilon(1e-12));
    CHECK(p.variance[t] == Approx(sf2 - kx * kx / v).epsilon(1e-12));
    CHECK(p.gradient(0, t) == Approx(dkx * r / v).epsilon(1e-12).margin(1e-14));
    CHECK(p.gradient_cov(0, t) == Approx(sf2 / (l * l) - dkx * dkx / v).epsilon(1e-12));
  }
  CHECK(gp.log_marginal_likelihood() == Approx(-0.5 * r * r / v - 0.5 * std::log(v) - 0.5 * std::log(2 * M_PI)).epsilon(1e-13));
}

TEST_CASE("posterior mean and variance agree with a direct computation", "[gp]") {
  std::mt19937_64 rng(11);
  for (const std::string name : {"se", "matern52", "matern32", "wendland2", "wendland4", "thinplate"}) {
    for (int m_grad : {0, 5}) {
      INFO(name << " with " << m_grad << " gradient observations");
      auto d = circle_data(60, m_grad, rng);
      auto k = Kernel::Create(name, 2);
      VectorXd theta = k->log_params();
      theta[0] = std::log(0.8);
      for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(name == "thinplate" ? 6.0 : 1.1);
      k->set_log_params(theta);
      GaussianProcess gp(std::move(k), d);
      gp.fit();
      Direct direct(gp);
      Eigen::FullPivLU<MatrixXd> lu(direct.A);
      const VectorXd alpha = lu.solve(direct.r);
      MatrixXd Q(2, 7);
      for (int t = 0; t < 7; ++t) Q.col(t) = VectorXd::Random(2) * 2;
      const auto p = gp.predict(Q, true);
      const auto obs = observations(gp.data());
      for (int t = 0; t < Q.cols(); ++t) {
        for (int b = 0; b <= 2; ++b) {
          VectorXd c(obs.size());
          for (size_t i = 0; i < obs.size(); ++i) c[static_cast<int>(i)] = cov(gp.kernel(), obs[i].x, obs[i].type, Q.col(t), b);
          const double mean = (b == 0 ? gp.prior_mean() : 0.0) + c.dot(alpha);
          const double var_reduction = c.dot(lu.solve(c));
          const double prior = cov(gp.kernel(), Q.col(t), b, Q.col(t), b);
          if (b == 0) {
            CHECK(rel_close(p.mean[t], mean, 1e-9));
            CHECK(rel_close(p.variance[t], prior - var_reduction, 1e-9));
          } else {
            CHECK(rel_close(p.gradient(b - 1, t), mean, 1e-9));
            CHECK(rel_close(p.gradient_cov(b - 1, t * 2 + b - 1), prior - var_reduction, 1e-9));
          }
        }
      }
      CHECK(rel_close(gp.log_marginal_likelihood(), direct.lml(), 1e-10));
      // Joint prediction is consistent with the pointwise one.
      const auto joint = gp.predict_joint(Q, true);
      for (int t = 0; t < Q.cols(); ++t) {
        CHECK(rel_close(joint.mean[t], p.mean[t], 1e-10));
        CHECK(rel_close(joint.cov(t, t), p.variance[t], 1e-9));
        CHECK(rel_close(joint.mean[Q.cols() + t * 2 + 1], p.gradient(1, t), 1e-10));
        CHECK(rel_close(joint.cov(Q.cols() + t * 2, Q.cols() + t * 2 + 1), p.gradient_cov(0, t * 2 + 1), 1e-8));
      }
    }
  }
}

TEST_CASE("predicted gradient matches finite differences of the predicted mean", "[gp]") {
  std::mt19937_64 rng(5);
  for (int dim : {2, 3}) {
    auto d = circle_data(80, 0, rng, dim);
    auto k = Kernel::Create("matern52", dim);
    GaussianProcess gp(std::move(k), d);
    gp.fit();
    MatrixXd Q = MatrixXd::Random(dim, 6);
    const auto p = gp.predict(Q, true);
    const double h = 1e-5;
    for (int t = 0; t < Q.cols(); ++t)
      for (int i = 0; i < dim; ++i) {
        MatrixXd Qp = Q.col(t), Qm = Q.col(t);
        Qp(i, 0) += h;
        Qm(i, 0) -= h;
        const double fd = (gp.predict_mean(Qp)[0] - gp.predict_mean(Qm)[0]) / (2 * h);
        CHECK(p.gradient(i, t) == Approx(fd).epsilon(1e-6).margin(1e-8));
      }
  }
}

TEST_CASE("predict_mean with gradients equals predict's mean and gradient on every path", "[gp]") {
  // The compact sparse path, the dense one, a subset back end's weights, gradient observations,
  // and an ellipsoid prior mean; the gradient also against central differences of the mean.
  std::mt19937_64 rng(12);
  struct Case {
    std::string kernel, solver;
    int grads;
    bool ellipsoid;
  };
  for (const Case& c : {Case{"wendland4", "sparse", 0, false}, Case{"wendland4", "sparse", 0, true},
                        Case{"se", "dense", 0, false}, Case{"se", "dense", 6, false}, Case{"se", "sor", 0, false}}) {
    INFO(c.kernel << " on " << c.solver << ", " << c.grads << " gradient observations");
    const TrainingData d = circle_data(150, c.grads, rng, 3);
    auto k = path_kernel_3d(c.kernel);
    GpOptions o = path_options(c.solver);
    if (c.ellipsoid) {
      o.mean.kind = PriorMean::Kind::Ellipsoid;
      o.mean.center = Eigen::Vector3d(0.1, 0.0, -0.1);
      o.mean.radii = Eigen::Vector3d(1.0, 0.8, 1.2);
      o.mean.axes = Eigen::Matrix3d::Identity();
    }
    GaussianProcess gp(std::move(k), d, o);
    REQUIRE(gp.fit().ok());
    const MatrixXd Q = MatrixXd::Random(3, 9);
    const Prediction p = gp.predict(Q, true);
    const VectorXd m = gp.predict_mean(Q, true);
    REQUIRE(m.size() == 36);
    const double scale = 1 + p.gradient.cwiseAbs().maxCoeff();
    CHECK((m.head(9) - p.mean).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((m.tail(27) - Eigen::Map<const VectorXd>(p.gradient.data(), 27)).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK(gp.predict_mean(Q, false) == gp.predict_mean(Q));
    const double h = 1e-5;
    for (int i = 0; i < 3; ++i) {
      MatrixXd Qp = Q.col(4), Qm = Q.col(4);
      Qp(i, 0) += h;
      Qm(i, 0) -= h;
      CHECK(m[9 + 4 * 3 + i] == Approx((gp.predict_mean(Qp)[0] - gp.predict_mean(Qm)[0]) / (2 * h)).epsilon(1e-6).margin(1e-7));
    }
  }
}

TEST_CASE("predict_joint_groups equals predict_joint on each group", "[gp]") {
  // Groups of 2 points (8 entries in 3-D), more groups than one batch holds (1024 columns).
  std::mt19937_64 rng(13);
  struct Case {
    std::string kernel, solver;
    int grads;
  };
  for (const Case& c : {Case{"wendland4", "sparse", 0}, Case{"se", "dense", 0}, Case{"se", "dense", 5}, Case{"se", "sor", 0}}) {
    INFO(c.kernel << " on " << c.solver << ", " << c.grads << " gradient observations");
    const TrainingData d = circle_data(200, c.grads, rng, 3);
    auto k = path_kernel_3d(c.kernel);
    GpOptions o = path_options(c.solver);
    GaussianProcess gp(std::move(k), d, o);
    REQUIRE(gp.fit().ok());
    MatrixXd Q = MatrixXd::Random(3, 2 * 150);
    Q.col(7).setConstant(9.0);  // beyond every observation's support (compact): its prior
    const auto groups = gp.predict_joint_groups(Q, 2);
    REQUIRE(groups.size() == 150);
    for (Eigen::Index g : {0, 3, 127, 128, 149}) {
      const JointPrediction one = gp.predict_joint(Q.middleCols(2 * g, 2), true);
      const JointPrediction& j = groups[static_cast<std::size_t>(g)];
      REQUIRE(j.mean.size() == 8);
      CHECK(j.T == 2);
      CHECK((j.mean - one.mean).cwiseAbs().maxCoeff() <= 1e-11 * (1 + one.mean.cwiseAbs().maxCoeff()));
      CHECK((j.cov - one.cov).cwiseAbs().maxCoeff() <= 1e-10 * one.cov.cwiseAbs().maxCoeff());
    }
  }
  GaussianProcess gp(Kernel::Create("se", 3), circle_data(20, 0, rng, 3));
  REQUIRE(gp.fit().ok());
  CHECK_THROWS_AS(gp.predict_joint_groups(MatrixXd::Zero(3, 5), 2), gpis::Error);
}

TEST_CASE("LML gradient matches finite differences", "[gp][lml]") {
  std::mt19937_64 rng(9);
  for (const std::string name : {"se", "matern32", "wendland2", "thinplate"}) {
    for (bool learn_noise : {false, true}) {
      for (int m_grad : {0, 4}) {
        INFO(name << " learn_noise " << learn_noise << " gradients " << m_grad);
        auto d = circle_data(40, m_grad, rng);
        GpOptions o;
        o.learn_noise = learn_noise;
        auto k = Kernel::Create(name, 2, true);
        GaussianProcess gp(std::move(k), d, o);
        VectorXd theta = gp.log_params();
        theta[0] = std::log(0.9);
        theta[1] = std::log(name == "thinplate" ? 7.0 : 1.2);
        theta[2] = std::log(name == "thinplate" ? 6.0 : 0.8);
        if (learn_noise) theta[3] = std::log(1.7);
        gp.set_log_params(theta);
        gp.fit();
        const VectorXd g = gp.lml_gradient();
        const double h = 1e-5;
        for (int p = 0; p < theta.size(); ++p) {
          VectorXd tp = theta, tm = theta;
          tp[p] += h;
          tm[p] -= h;
          gp.set_log_params(tp);
          gp.fit();
          const double lp = gp.log_marginal_likelihood();
          gp.set_log_params(tm);
          gp.fit();
          const double lm = gp.log_marginal_likelihood();
          INFO("param " << p);
          CHECK(g[p] == Approx((lp - lm) / (2 * h)).epsilon(1e-5).margin(1e-6));
        }
      }
    }
  }
}

TEST_CASE("joint (f, grad f) covariance matches sample covariances of posterior draws", "[gp][mc]") {
  // Independent route: Matheron's rule. Draw the prior jointly at the training
  // inputs (plus noise) and the queries, then f_post = f_q + C^T A^{-1} (y - y_prior).
  // Each draw is an exact posterior sample; compare sample moments with predict_joint.
  std::mt19937_64 rng(21);
  auto d = circle_data(25, 0, rng);
  auto k = Kernel::Create("se", 2);
  GaussianProcess gp(std::move(k), d);
  gp.fit();
  MatrixXd Q(2, 3);
  Q << 0.9, 1.0, 1.1, 0.1, 0.0, -0.1;
  const auto joint = gp.predict_joint(Q, true);
  const int n = 25, q = static_cast<int>(joint.mean.size());
  Direct direct(gp);
  const MatrixXd C = gp.cross_covariance(Q, true);
  const MatrixXd P = gp.prior_covariance(Q, true);
  MatrixXd S(n + q, n + q);
  S << direct.A, C, C.transpose(), P;
  Eigen::LLT<MatrixXd> llt(S + 1e-12 * MatrixXd::Identity(n + q, n + q));
  REQUIRE(llt.info() == Eigen::Success);
  const MatrixXd L = llt.matrixL();
  const MatrixXd gain = direct.A.fullPivLu().solve(C);  // A^{-1} C
  const int N = 40000;
  std::normal_distribution<double> z;
  MatrixXd samples(q, N);
  for (int s = 0; s < N; ++s) {
    VectorXd e(n + q);
    for (int i = 0; i < n + q; ++i) e[i] = z(rng);
    const VectorXd prior = L * e;
    samples.col(s) = joint.mean + prior.tail(q) - gain.transpose() * prior.head(n);
  }
  const VectorXd mean = samples.rowwise().mean();
  const MatrixXd centred = samples.colwise() - mean;
  const MatrixXd sample_cov = centred * centred.transpose() / (N - 1);
  // Standard error of a sample covariance entry: sqrt((S_ii S_jj + S_ij^2) / N);
  // of a mean: sqrt(S_ii / N). 5 standard errors over q^2 = 81 entries.
  for (int i = 0; i < q; ++i) {
    CHECK(std::abs(mean[i] - joint.mean[i]) <= 5 * std::sqrt(joint.cov(i, i) / N) + 1e-12);
    for (int j = 0; j < q; ++j) {
      const double se = std::sqrt((joint.cov(i, i) * joint.cov(j, j) + joint.cov(i, j) * joint.cov(i, j)) / N);
      INFO(i << "," << j);
      CHECK(std::abs(sample_cov(i, j) - joint.cov(i, j)) <= 5 * se + 1e-12);
    }
  }
}

TEST_CASE("duplicate points with noise still fit, bad inputs are refused", "[gp]") {
  TrainingData d;
  d.dim = 2;
  d.X = MatrixXd::Zero(2, 50);  // 50 copies of one point
  d.y = VectorXd::LinSpaced(50, -0.1, 0.1);
  d.noise_var = VectorXd::Constant(50, 0.01);
  GaussianProcess gp(Kernel::Create("se", 2), d);
  REQUIRE(gp.fit().ok());
  const auto p = gp.predict(MatrixXd::Zero(2, 1));
  // 50 independent readings of one value: the posterior mean shrinks their average (0)
  // towards the prior mean, with precision 50 / 0.01 + 1 / sf2.
  const double precision = 50 / 0.01 + 1.0;
  CHECK(p.mean[0] == Approx((0 * 50 / 0.01 + gp.prior_mean() * 1.0) / precision).epsilon(1e-9));
  CHECK(p.variance[0] == Approx(1 / precision).epsilon(1e-9));

  TrainingData bad = d;
  bad.noise_var[3] = 0;
  CHECK_THROWS_WITH(GaussianProcess(Kernel::Create("se", 2), bad), Catch::Contains("noise of point 4"));
  bad = d;
  bad.y[1] = std::nan("");
  CHECK_THROWS_WITH(GaussianProcess(Kernel::Create("se", 2), bad), Catch::Contains("not finite"));
  bad = d;
  bad.X.resize(2, 0);
  bad.y.resize(0);
  bad.noise_var.resize(0);
  CHECK_THROWS_WITH(GaussianProcess(Kernel::Create("se", 2), bad), Catch::Contains("no value observations"));
  CHECK_THROWS_WITH(GaussianProcess(Kernel::Create("se", 3), d), Catch::Contains("3-D"));
}

TEST_CASE("not positive definite even after jitter fails with a clear status", "[gp]") {
  // The thin-plate covariance is positive semi-definite only when R covers the
  // data (Williams & Fitzgibbon); with R = 0.3 on a unit square its Gram matrix
  // has eigenvalues near -0.4, far beyond any jitter.
  TrainingData d;
  d.dim = 2;
  d.X.resize(2, 100);
  for (int i = 0; i < 100; ++i) d.X.col(i) << (i % 10) * 0.1, (i / 10) * 0.1;
  d.y = d.X.row(0).transpose();
  d.noise_var = VectorXd::Constant(100, 1e-6);
  GpOptions o;
  auto k = Kernel::Create("thinplate", 2);
  VectorXd theta(2);
  theta << 0, std::log(0.3);
  k->set_log_params(theta);
  GaussianProcess gp(std::move(k), d, o);
  try {
    gp.fit();
    FAIL("expected a numerical error");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Numerical);
    CHECK_THAT(e.what(), Catch::Contains("not positive definite") && Catch::Contains("jitter"));
  }
  // A numerically rank-deficient but PSD matrix (SE, long length scale, dense
  // grid, no real noise) is rescued by the jitter allowance, and the summary says so.
  d.noise_var.setConstant(1e-300);
  auto k2 = Kernel::Create("se", 2);
  VectorXd theta2(3);
  theta2 << 0, std::log(20.0), std::log(20.0);
  k2->set_log_params(theta2);
  GaussianProcess gp2(std::move(k2), d, GpOptions{});
  const auto& s = gp2.fit();
  CHECK(s.ok());
  CHECK(s.jitter > 0);
  CHECK(s.jitter_attempts > 0);
  CHECK_THAT(s.message, Catch::Contains("jitter"));
}

TEST_CASE("the noise scale's bounds can be set after construction", "[gp]") {
  std::mt19937_64 rng(3);
  GpOptions options;
  options.learn_noise = true;
  GaussianProcess gp(Kernel::Create("se", 2), circle_data(20, 0, rng), options);
  const int noise = gp.num_params() - 1;
  CHECK(gp.param_names()[static_cast<size_t>(noise)] == "log_noise_scale");
  CHECK(gp.lower_bounds()[noise] == std::log(1e-3));
  gp.set_noise_bounds(std::log(0.5), std::log(2.0));
  CHECK(gp.lower_bounds()[noise] == std::log(0.5));
  CHECK(gp.upper_bounds()[noise] == std::log(2.0));
  CHECK(gp.options().noise_scale_upper == std::log(2.0));
  // The optimiser stays inside them: a start outside is clamped, the optimum is in range.
  gp.set_log_params([&] {
    Eigen::VectorXd t = gp.log_params();
    t[noise] = std::log(10.0);
    return t;
  }());
  gpis::gp::OptimizerOptions oo;
  oo.restarts = 1;
  const auto report = gpis::gp::optimize_hyperparameters(gp, oo);
  CHECK(report.best >= 0);
  CHECK(gp.log_params()[noise] >= std::log(0.5) - 1e-12);
  CHECK(gp.log_params()[noise] <= std::log(2.0) + 1e-12);
  for (const auto& [lo, hi] : {std::pair{1.0, 1.0}, std::pair{2.0, 1.0}, std::pair{std::nan(""), 1.0},
                              std::pair{0.0, std::numeric_limits<double>::infinity()}}) {
    CHECK_THROWS_AS(gp.set_noise_bounds(lo, hi), gpis::Error);
  }
  CHECK(gp.upper_bounds()[noise] == std::log(2.0));  // unchanged by the refused calls
}
