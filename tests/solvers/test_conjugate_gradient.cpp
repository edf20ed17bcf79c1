// Conjugate-gradient back end: solves to the tolerance for each preconditioner,
// reported non-convergence, matrix-free path, and the stochastic LML (SLQ +
// Hutchinson) against the exact values within the reported standard errors.
#include <catch2/catch.hpp>
#include <Eigen/Dense>

#include "gpis/error.h"
#include "gpis/solvers/conjugate_gradient.h"
#include "se_source.h"

using namespace gpis::solvers;
using gpis_test::SeSource;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
VectorXd theta0() { return (VectorXd(3) << 0.0, std::log(0.3), 0.0).finished(); }
SolverOptions cg_options(const std::string& pc) {
  SolverOptions o;
  o.type = "cg";
  o.preconditioner = pc;
  o.preconditioner_rank = 30;
  o.tolerance = 1e-10;
  o.probe_vectors = 64;
  return o;
}
MatrixXd rhs(Index n) {
  MatrixXd B(n, 4);
  for (Index i = 0; i < B.size(); ++i) B.data()[i] = std::sin(0.37 * static_cast<double>(i)) + 0.1;
  return B;
}
}  // namespace

TEST_CASE("cg solves to its tolerance with every preconditioner", "[solvers][cg]") {
  const SeSource src = SeSource::random(300, 2, theta0());
  const MatrixXd A = src.matrix(), B = rhs(300);
  const Eigen::LLT<MatrixXd> llt(A);
  const MatrixXd Xref = llt.solve(B);
  // |x - x*| / |x*| <= cond(A) * residual; cond(A) here is ~1e4, so 1e-10 -> 1e-6.
  const double cond = [&] {
    const Eigen::SelfAdjointEigenSolver<MatrixXd> e(A);
    return e.eigenvalues().maxCoeff() / e.eigenvalues().minCoeff();
  }();
  std::map<std::string, int> iterations;
  for (const std::string pc : {"none", "jacobi", "pivchol"}) {
    INFO("preconditioner " << pc);
    ConjugateGradient cg(cg_options(pc));
    REQUIRE(cg.compute(src).ok());
    CHECK_THAT(cg.summary().message, Catch::Contains(pc));
    const MatrixXd X = cg.solve(B);
    CHECK(cg.summary().ok());
    CHECK(cg.summary().residual <= 10 * 1e-10);
    CHECK((A * X - B).norm() <= 10 * 1e-10 * B.norm() * 2);
    CHECK((X - Xref).norm() <= 20 * cond * 1e-10 * Xref.norm());
    iterations[pc] = cg.summary().iterations;
    CHECK(cg.inverse_quadratic(B).isApprox(B.transpose() * Xref, 1e-6));
  }
  // Rank-30 pivoted Cholesky captures the top of the SE spectrum: far fewer iterations.
  CHECK(iterations["pivchol"] < iterations["none"] / 2);
}

TEST_CASE("cg that runs out of iterations reports NO_CONVERGENCE with iterations and residual", "[solvers][cg]") {
  const SeSource src = SeSource::random(200, 3, theta0());
  SolverOptions o = cg_options("none");
  o.max_iterations = 3;
  ConjugateGradient cg(o);
  REQUIRE(cg.compute(src).ok());
  const MatrixXd X = cg.predictive_weights(rhs(200).col(0));
  CHECK(X.allFinite());
  CHECK(cg.summary().termination == TerminationType::NO_CONVERGENCE);
  CHECK(cg.summary().iterations == 3);
  CHECK(cg.summary().residual > 1e-10);
  CHECK_THAT(cg.summary().message, Catch::Contains("did not converge") && Catch::Contains("3 iterations") &&
                                       Catch::Contains("relative residual"));
}

TEST_CASE("cg matrix-free products equal the explicit ones, no persistent source is refused", "[solvers][cg]") {
  const SeSource src = SeSource::random(150, 4, theta0());
  SolverOptions o = cg_options("pivchol");
  ConjugateGradient dense_op(o);
  REQUIRE(dense_op.compute(src).ok());
  o.max_matrix_gb = 0;  // force matrix-free
  ConjugateGradient free_op(o);
  REQUIRE(free_op.compute(src).ok());
  CHECK(free_op.matrix_free());
  CHECK(!dense_op.matrix_free());
  const MatrixXd B = rhs(150);
  CHECK(free_op.multiply(B).isApprox(src.matrix() * B, 1e-12));
  CHECK(free_op.solve(B).isApprox(dense_op.solve(B), 1e-8));
  const SeSource kept(src.X(), src.noise_diagonal(), VectorXd::Zero(3), false);
  ConjugateGradient refused(o);
  CHECK(refused.compute(kept).termination == TerminationType::FATAL_ERROR);
  CHECK_THAT(refused.summary().message, Catch::Contains("matrix-free"));
  SolverOptions bad = cg_options("ilu");
  CHECK(ConjugateGradient(bad).compute(src).termination == TerminationType::FATAL_ERROR);
}

TEST_CASE("cg stochastic LML and gradient agree with the exact values within 4 standard errors", "[solvers][cg]") {
  const SeSource src = SeSource::random(250, 5, theta0());
  const MatrixXd A = src.matrix();
  const Eigen::LLT<MatrixXd> llt(A);
  VectorXd r(250);
  for (Index i = 0; i < 250; ++i) r[i] = std::cos(2 * src.X()(0, i)) + 0.3 * src.X()(1, i);
  const VectorXd alpha = llt.solve(r);
  const double logdet = 2 * MatrixXd(llt.matrixL()).diagonal().array().log().sum();
  const double lml = -0.5 * r.dot(alpha) - 0.5 * logdet - 125 * std::log(2 * M_PI);
  const MatrixXd W = alpha * alpha.transpose() - llt.solve(MatrixXd::Identity(250, 250));
  const VectorXd grad = 0.5 * src.contract_param_gradient(W);
  for (const std::string pc : {"none", "jacobi", "pivchol"}) {
    INFO("preconditioner " << pc);
    SolverOptions o = cg_options(pc);
    o.tolerance = 1e-8;  // the solve error (cond ~1e4 x 1e-8) is far below the stochastic error
    o.probe_vectors = 32;
    ConjugateGradient cg(o);
    REQUIRE(cg.compute(src).ok());
    const auto est = cg.log_marginal_likelihood(src, r, true);
    CHECK(cg.summary().ok());
    // The probes are fixed by the seed, so this is one draw of a mean of 32 probes;
    // a 4-SE band holds with probability ~0.9999 under the CLT.
    CHECK(est.standard_error > 0);
    CHECK(std::abs(est.value - lml) <= 4 * est.standard_error);
    REQUIRE(est.gradient.size() == 3);
    for (int p = 0; p < 3; ++p) {
      INFO("parameter " << p << ": " << est.gradient[p] << " +- " << est.gradient_standard_error[p] << " vs " << grad[p]);
      CHECK(est.gradient_standard_error[p] > 0);
      CHECK(std::abs(est.gradient[p] - grad[p]) <= 4 * est.gradient_standard_error[p]);
    }
    // The same seed gives the same estimate (what a gradient optimiser needs).
    CHECK(cg.log_marginal_likelihood(src, r, false).value == est.value);
    // The pivoted-Cholesky preconditioner captures most of log det: its SE is the smallest.
    if (pc == "pivchol") CHECK(est.standard_error < 0.05 * std::abs(lml));
  }
}
