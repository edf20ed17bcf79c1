// One test body, run against every registered back end on the same matrix.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <random>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/solvers/solver.h"

using namespace gpis::solvers;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

// An explicit SPD matrix A(theta) = sum_p exp(theta_p) M_p + D, with known derivatives.
class ExplicitSource final : public CovarianceSource {
 public:
  ExplicitSource(std::vector<MatrixXd> parts, VectorXd theta, VectorXd noise)
      : parts_(std::move(parts)), theta_(std::move(theta)), noise_(std::move(noise)) {}
  MatrixXd matrix() const {
    MatrixXd A = noise_.asDiagonal();
    for (size_t p = 0; p < parts_.size(); ++p) A += std::exp(theta_[static_cast<Index>(p)]) * parts_[p];
    return A;
  }
  Index size() const override { return noise_.size(); }
  int num_params() const override { return static_cast<int>(parts_.size()); }
  void assemble_lower(MatrixXd& A) const override { A = matrix(); }
  void multiply(const MatrixXd& X, MatrixXd& Y) const override { Y = matrix() * X; }
  MatrixXd block(const std::vector<Index>& rows, const std::vector<Index>& cols) const override {
    const MatrixXd A = matrix() - MatrixXd(noise_.asDiagonal());
    MatrixXd out(static_cast<Index>(rows.size()), static_cast<Index>(cols.size()));
    for (size_t i = 0; i < rows.size(); ++i)
      for (size_t j = 0; j < cols.size(); ++j) out(static_cast<Index>(i), static_cast<Index>(j)) = A(rows[i], cols[j]);
    return out;
  }
  VectorXd noise_diagonal() const override { return noise_; }
  VectorXd contract_param_gradient(const MatrixXd& W) const override {
    const MatrixXd Wf = W.selfadjointView<Eigen::Lower>();
    VectorXd g(num_params());
    for (size_t p = 0; p < parts_.size(); ++p)
      g[static_cast<Index>(p)] = std::exp(theta_[static_cast<Index>(p)]) * (Wf.cwiseProduct(parts_[p])).sum();
    return g;
  }

 private:
  std::vector<MatrixXd> parts_;
  VectorXd theta_, noise_;
};

ExplicitSource make_source(int n, std::mt19937_64& rng) {
  std::normal_distribution<double> z;
  std::vector<MatrixXd> parts;
  for (int p = 0; p < 2; ++p) {
    MatrixXd G(n, n / 2);
    for (Index i = 0; i < G.size(); ++i) G.data()[i] = z(rng);
    parts.push_back(G * G.transpose() / n);  // PSD, rank n/2
  }
  VectorXd theta(2);
  theta << 0.3, -0.5;
  return ExplicitSource(parts, theta, VectorXd::Constant(n, 0.1));
}

}  // namespace

TEST_CASE("every back end agrees with Eigen on one SPD system", "[solvers]") {
  for (const auto& name : SolverNames()) {
    // The approximate back ends (cg: iterative and stochastic; sor/sod: subset models)
    // are checked against dense in test_conjugate_gradient.cpp, test_subset_of_regressors.cpp
    // and tests/gp/test_backends_agree.cpp.
    if (name == "cg" || name == "sor" || name == "sod") continue;
    INFO("back end " << name);
    std::mt19937_64 rng(1);
    const int n = 80;
    const ExplicitSource source = make_source(n, rng);
    const MatrixXd A = source.matrix();
    const Eigen::LDLT<MatrixXd> ldlt(A);
    SolverOptions options;
    options.type = name;
    auto solver = Solver::Create(options);
    REQUIRE(solver->name() == name);
    const Summary summary = solver->compute(source);
    REQUIRE(summary.ok());
    CHECK(summary.seconds >= 0);
    CHECK(!summary.message.empty());
    CHECK(solver->size() == n);

    MatrixXd B(n, 3);
    for (Index i = 0; i < B.size(); ++i) B.data()[i] = std::sin(0.37 * static_cast<double>(i));
    const MatrixXd X = solver->solve(B), Xref = ldlt.solve(B);
    CHECK((X - Xref).norm() <= 1e-10 * Xref.norm());
    const MatrixXd Q = solver->inverse_quadratic(B), Qref = B.transpose() * Xref;
    CHECK((Q - Qref).norm() <= 1e-10 * Qref.norm());
    const MatrixXd blocks = solver->inverse_quadratic_blocks(B, 1);
    for (int c = 0; c < 3; ++c) CHECK(blocks(0, c) == Approx(Qref(c, c)).epsilon(1e-10));
    const double logdet_ref = ldlt.vectorD().array().log().sum();
    CHECK(solver->log_determinant() == Approx(logdet_ref).epsilon(1e-12));

    // LML gradient 1/2 tr((a a^T - A^{-1}) dA) against an explicit trace.
    const VectorXd r = B.col(0), alpha = ldlt.solve(r);
    const VectorXd g = solver->lml_gradient(source, alpha);
    const MatrixXd Ainv = ldlt.solve(MatrixXd::Identity(n, n));
    const MatrixXd W = alpha * alpha.transpose() - Ainv;
    CHECK(g.size() == 2);
    for (int p = 0; p < 2; ++p) {
      const MatrixXd Wf = W;
      const double ref = 0.5 * source.contract_param_gradient(Wf)[p];
      CHECK(g[p] == Approx(ref).epsilon(1e-9));
    }
  }
}

TEST_CASE("unknown back end names the flag and lists the choices", "[solvers]") {
  SolverOptions options;
  options.type = "magic";
  CHECK_THROWS_WITH(Solver::Create(options), Catch::Contains("--solver") && Catch::Contains("magic") &&
                                                 Catch::Contains("dense"));
}

TEST_CASE("calls before a successful compute are refused", "[solvers]") {
  for (const auto& name : SolverNames()) {
    SolverOptions options;
    options.type = name;
    auto solver = Solver::Create(options);
    CHECK_THROWS_AS(solver->solve(MatrixXd::Zero(3, 1)), gpis::Error);
    CHECK_THROWS_AS(solver->log_determinant(), gpis::Error);
  }
}

namespace {
// A covariance far larger than any machine: only size() may be asked, everything else
// would allocate and so must not be reached.
class HugeSource final : public CovarianceSource {
 public:
  Index size() const override { return 2'000'000'000; }
  int num_params() const override { return 2; }
  [[noreturn]] static void reached() { throw std::logic_error("the back end allocated before checking memory"); }
  void assemble_lower(MatrixXd&) const override { reached(); }
  void multiply(const MatrixXd&, MatrixXd&) const override { reached(); }
  MatrixXd block(const std::vector<Index>&, const std::vector<Index>&) const override { reached(); }
  VectorXd noise_diagonal() const override { reached(); }
  VectorXd contract_param_gradient(const MatrixXd&) const override { reached(); }
};
}  // namespace

TEST_CASE("every back end estimates its memory first and refuses with the numbers", "[solvers]") {
  const HugeSource huge;
  for (const auto& name : SolverNames()) {
    INFO("back end " << name);
    SolverOptions options;
    options.type = name;
    auto solver = Solver::Create(options);
    const Summary s = solver->compute(huge);
    CHECK(s.termination == TerminationType::FAILURE);
    CHECK_THAT(s.message, Catch::Contains("GB") && Catch::Contains("available"));
  }
}

TEST_CASE("every back end stops at each poll of its stop hook, and fits again after it", "[solvers]") {
  for (const auto& name : SolverNames()) {
    INFO("back end " << name);
    std::mt19937_64 rng(2);
    const int n = 80;
    const ExplicitSource source = make_source(n, rng);
    const VectorXd b = VectorXd::LinSpaced(n, -1, 1);
    SolverOptions options;
    options.type = name;
    options.inducing = 20;  // sor and sod need m < n
    const auto run = [&](Solver& solver) {
      REQUIRE(solver.compute(source).ok());
      return VectorXd(solver.predictive_weights(b));
    };
    const VectorXd reference = run(*Solver::Create(options));

    auto solver = Solver::Create(options);
    int polls = 0;
    solver->set_cancelled([&] { ++polls; return false; });
    CHECK(run(*solver) == reference);  // a hook that never stops changes nothing
    CHECK(polls >= 1);
    for (int k = 1; k <= polls; ++k) {
      INFO("stopped at poll " << k << " of " << polls);
      int seen = 0;
      solver->set_cancelled([&] { return ++seen == k; });
      bool computed = false;
      CHECK_THROWS_AS((solver->compute(source), computed = true, solver->predictive_weights(b)), gpis::Cancelled);
      CHECK(seen == k);
      if (!computed) {  // stopped inside compute(): left unfactorised
        CHECK_FALSE(solver->summary().ok());
        CHECK_THROWS_AS(solver->solve(b), gpis::Error);
      }
    }
    solver->set_cancelled({});
    CHECK(run(*solver) == reference);
  }
}
