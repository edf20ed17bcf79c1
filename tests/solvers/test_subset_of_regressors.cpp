// Subset of regressors (eq. 8) and subset of data against their closed forms,
// against dense when the subset is all the data, and their LML gradients
// against central finite differences.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <set>

#include "gpis/error.h"
#include "gpis/solvers/inducing_selection.h"
#include "gpis/solvers/subset_of_regressors.h"
#include "se_source.h"

using namespace gpis::solvers;
using gpis_test::SeSource;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
VectorXd sor_theta0() { return (VectorXd(3) << 0.1, std::log(0.4), 0.2).finished(); }

VectorXd residual(const SeSource& s) {
  VectorXd r(s.size());
  for (Index i = 0; i < r.size(); ++i) r[i] = std::sin(3 * s.X()(0, i)) * std::cos(2 * s.X()(1, i));
  return r;
}

MatrixXd queries() {
  MatrixXd Q(2, 7);
  Q << -0.9, -0.5, 0.0, 0.3, 0.7, 1.5, 3.0,  // the last two outside the data
      0.2, -0.8, 0.1, 0.6, -0.3, 1.5, 3.0;
  return Q;
}

SolverOptions subset_options(const std::string& type, int m, const std::string& selection,
                             const std::string& variance = "dtc") {
  SolverOptions o;
  o.type = type;
  o.inducing = m;
  o.selection = selection;
  o.variance = variance;
  o.seed = 3;
  return o;
}

// Relative difference |a - b| / max(|b|, 1).
double rel(const MatrixXd& a, const MatrixXd& b) { return (a - b).norm() / std::max(b.norm(), 1.0); }
}  // namespace

TEST_CASE("sor matches its closed form with Q written out", "[solvers][sor]") {
  const SeSource src = SeSource::random(120, 11, sor_theta0());
  const VectorXd r = residual(src);
  const MatrixXd Q = queries(), C = src.cross(Q), P = SeSource(Q, VectorXd::Zero(Q.cols()), sor_theta0()).kernel_matrix();
  for (const std::string variance : {"sor", "dtc", "fitc"}) {
    INFO("variance " << variance);
    SubsetOfRegressors sor(subset_options("sor", 25, "random", variance));
    REQUIRE(sor.compute(src).ok());
    const auto& u = sor.inducing();
    REQUIRE(u.size() == 25);
    // The textbook forms (Quinonero-Candela & Rasmussen 2005, Table 1), no Woodbury:
    const MatrixXd K = src.kernel_matrix();
    MatrixXd Kfu(src.size(), 25), Kuu(25, 25), Kqu(Q.cols(), 25);
    for (Index a = 0; a < 25; ++a) {
      Kfu.col(a) = K.col(u[static_cast<size_t>(a)]);
      Kqu.col(a) = C.row(u[static_cast<size_t>(a)]).transpose();
      for (Index b = 0; b < 25; ++b) Kuu(a, b) = K(u[static_cast<size_t>(a)], u[static_cast<size_t>(b)]);
    }
    const MatrixXd Kuu_inv = Kuu.inverse();
    const MatrixXd Qff = Kfu * Kuu_inv * Kfu.transpose(), Qqf = Kqu * Kuu_inv * Kfu.transpose();
    const MatrixXd Qqq = Kqu * Kuu_inv * Kqu.transpose();
    VectorXd lambda = src.sigma2();
    if (variance == "fitc") lambda += (K - Qff).diagonal();
    const MatrixXd Asor = Qff + MatrixXd(lambda.asDiagonal());
    const Eigen::LDLT<MatrixXd> ldlt(Asor);
    // Tolerances: K_uu of 25 random points with l = 0.4 has condition ~1e5, so the
    // explicit inverse above loses ~5 digits; 1e-8 leaves a 10x margin.
    CHECK(sor.log_determinant() == Approx(ldlt.vectorD().array().log().sum()).epsilon(1e-8));
    CHECK(rel(sor.solve(r), ldlt.solve(r)) < 1e-8);
    const VectorXd mean_ref = Qqf * ldlt.solve(r);
    CHECK(rel(C.transpose() * sor.predictive_weights(r), mean_ref) < 1e-8);
    const MatrixXd prior = variance == "sor" ? Qqq : P;
    const MatrixXd cov_ref = prior - Qqf * ldlt.solve(Qqf.transpose());
    CHECK(rel(sor.predictive_covariance(C, P), cov_ref) < 1e-8);
    const MatrixXd blocks = sor.predictive_covariance_blocks(C, P.diagonal().transpose(), 1);
    for (Index q = 0; q < Q.cols(); ++q) CHECK(blocks(0, q) == Approx(cov_ref(q, q)).margin(1e-9));
    // SoR's own variance collapses far from the inducing points; DTC/FITC revert to the prior.
    if (variance == "sor") CHECK(cov_ref(6, 6) < 1e-6);
    else CHECK(cov_ref(6, 6) == Approx(P(6, 6)).epsilon(1e-6));
    const double lml_ref = -0.5 * r.dot(ldlt.solve(r)) - 0.5 * ldlt.vectorD().array().log().sum() -
                           0.5 * static_cast<double>(r.size()) * std::log(2 * M_PI);
    CHECK(sor.log_marginal_likelihood(src, r, false).value == Approx(lml_ref).epsilon(1e-9));
  }
}

TEST_CASE("sor (dtc, fitc) and sod with the subset = all data equal the exact GP", "[solvers][sor]") {
  // l = 0.15 on 60 points keeps K well conditioned (~1e3), so K_uu^{-1} is accurate.
  VectorXd th = sor_theta0();
  th[1] = std::log(0.15);
  const SeSource src = SeSource::random(60, 5, th);
  const VectorXd r = residual(src);
  const MatrixXd Q = queries(), C = src.cross(Q), P = SeSource(Q, VectorXd::Zero(Q.cols()), th).kernel_matrix();
  const Eigen::LDLT<MatrixXd> ldlt(src.matrix());
  const VectorXd mean_ref = C.transpose() * ldlt.solve(r);
  const MatrixXd cov_ref = P - C.transpose() * ldlt.solve(C);
  const double logdet_ref = ldlt.vectorD().array().log().sum();
  for (const auto& [type, variance] : std::vector<std::pair<std::string, std::string>>{
           {"sor", "dtc"}, {"sor", "fitc"}, {"sod", "dtc"}}) {
    for (const std::string selection : {"random", "farthest", "greedy"}) {
      INFO(type << " " << variance << " " << selection);
      auto solver = Solver::Create(subset_options(type, 60, selection, variance));
      REQUIRE(solver->compute(src).ok());
      CHECK(solver->log_determinant() == Approx(logdet_ref).epsilon(1e-9));
      CHECK(rel(C.transpose() * solver->predictive_weights(r), mean_ref) < 1e-9);
      CHECK(rel(solver->predictive_covariance(C, P), cov_ref) < 1e-9);
    }
  }
}

TEST_CASE("sor and sod LML gradients agree with central finite differences", "[solvers][sor]") {
  const SeSource src = SeSource::random(80, 7, sor_theta0());
  const VectorXd r = residual(src);
  for (const auto& [type, variance] : std::vector<std::pair<std::string, std::string>>{
           {"sor", "dtc"}, {"sor", "fitc"}, {"sod", "dtc"}}) {
    for (const std::string selection : {"random", "farthest"}) {
      INFO(type << " " << variance << " " << selection);
      const SolverOptions o = subset_options(type, 20, selection, variance);
      auto solver = Solver::Create(o);
      REQUIRE(solver->compute(src).ok());
      const auto est = solver->log_marginal_likelihood(src, r, true);
      REQUIRE(est.gradient.size() == 3);
      // h = 1e-5: truncation ~h^2 |L'''| ~ 1e-9, rounding ~1e-16 |L| / h ~ 1e-9.
      const double h = 1e-5;
      for (int p = 0; p < 3; ++p) {
        VectorXd tp = sor_theta0(), tm = sor_theta0();
        tp[p] += h;
        tm[p] -= h;
        auto sp = Solver::Create(o), sm = Solver::Create(o);
        const SeSource srcp = src.with_theta(tp), srcm = src.with_theta(tm);
        REQUIRE(sp->compute(srcp).ok());
        REQUIRE(sm->compute(srcm).ok());
        // The subset must not move with theta for a derivative to exist (it does not here).
        const double fd = (sp->log_marginal_likelihood(srcp, r, false).value -
                           sm->log_marginal_likelihood(srcm, r, false).value) / (2 * h);
        CHECK(est.gradient[p] == Approx(fd).epsilon(1e-6).margin(1e-6));
      }
    }
  }
}

TEST_CASE("selection rules: sizes, distinct indices, farthest point and greedy order", "[solvers][sor]") {
  const SeSource src = SeSource::random(50, 9, sor_theta0());
  for (const std::string rule : {"random", "farthest", "greedy"}) {
    const InducingSet set = select_inducing(src, 17, rule, 4);
    CHECK(set.indices.size() == 17);
    CHECK(std::set<Index>(set.indices.begin(), set.indices.end()).size() == 17);
  }
  CHECK(select_inducing(src, 17, "random", 4).indices == select_inducing(src, 17, "random", 4).indices);
  // Farthest point in the kernel metric equals farthest point in the input space for
  // the SE kernel (d^2 = 2 sf^2 (1 - exp(-r^2/2l^2)) is increasing in r), from the same start.
  const InducingSet far = select_inducing(src, 10, "farthest", 4);
  std::vector<Index> ref{far.indices[0]};
  VectorXd nearest = VectorXd::Constant(50, INFINITY);
  for (int a = 1; a < 10; ++a) {
    for (Index i = 0; i < 50; ++i) nearest[i] = std::min(nearest[i], (src.X().col(i) - src.X().col(ref.back())).norm());
    Index next;
    nearest.maxCoeff(&next);
    ref.push_back(next);
  }
  CHECK(far.indices == ref);
  // Greedy = pivoted Cholesky: with equal prior variances the first pivot is index 0,
  // the second the point least correlated with it (largest posterior variance).
  const InducingSet greedy = select_inducing(src, 2, "greedy", 4);
  const MatrixXd K = src.kernel_matrix();
  Index least;
  K.col(0).minCoeff(&least);
  CHECK(greedy.indices[0] == 0);
  CHECK(greedy.indices[1] == least);
}

TEST_CASE("subset sizes outside [1, n] and unknown options are refused with FATAL_ERROR", "[solvers][sor]") {
  const SeSource src = SeSource::random(30, 1, sor_theta0());
  for (const std::string type : {"sor", "sod"}) {
    for (int m : {0, -3, 31}) {
      auto solver = Solver::Create(subset_options(type, m, "random"));
      const Summary s = solver->compute(src);
      CHECK(s.termination == TerminationType::FATAL_ERROR);
      CHECK_THAT(s.message, Catch::Contains("--inducing") && Catch::Contains("n = 30"));
      CHECK_THROWS_AS(solver->solve(MatrixXd::Zero(30, 1)), gpis::Error);
    }
    auto bad = Solver::Create(subset_options(type, 5, "psychic"));
    CHECK(bad->compute(src).termination == TerminationType::FATAL_ERROR);
    CHECK_THAT(bad->summary().message, Catch::Contains("psychic"));
  }
  auto bad_variance = Solver::Create(subset_options("sor", 5, "random", "vfe"));
  CHECK(bad_variance->compute(src).termination == TerminationType::FATAL_ERROR);
}
