// The dense back end's tiled factorisation (used when a stop hook is set and n is above
// DenseCholesky::kUntiledCholeskyMax) against LAPACK's one dpotrf call on the same matrix.
#include <catch2/catch.hpp>
#include <Eigen/Dense>

#include <cmath>

#include "gpis/cancelled.h"
#include "gpis/solvers/dense_cholesky.h"

using gpis::solvers::CovarianceSource;
using gpis::solvers::DenseCholesky;
using gpis::solvers::SolverOptions;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
// A_ij = 0.5 + 0.3 cos(0.01 (i - j)) + delta_ij d_i: a rank-3 positive semi-definite part plus a
// diagonal, so the factor is dense and every tile's trailing update matters. Cheap to assemble.
class DenseSource final : public CovarianceSource {
 public:
  explicit DenseSource(VectorXd d) : d_(std::move(d)) {}
  Index size() const override { return d_.size(); }
  int num_params() const override { return 0; }
  void assemble_lower(MatrixXd& A) const override {
    const Index n = size();
    A.resize(n, n);
    for (Index j = 0; j < n; ++j)
      for (Index i = j; i < n; ++i) A(i, j) = 0.5 + 0.3 * std::cos(0.01 * static_cast<double>(i - j));
    A.diagonal() += d_;
  }
  void multiply(const MatrixXd&, MatrixXd&) const override { unused(); }
  MatrixXd block(const std::vector<Index>&, const std::vector<Index>&) const override { unused(); }
  VectorXd noise_diagonal() const override { return d_; }
  VectorXd contract_param_gradient(const MatrixXd&) const override { return VectorXd(); }

 private:
  [[noreturn]] static void unused() { throw std::logic_error("the dense back end does not call this"); }
  VectorXd d_;
};
const int kTiledN = DenseCholesky::kUntiledCholeskyMax + 300;  // 9 tiles, the last one partial
VectorXd well_conditioned_diagonal() {
  VectorXd d(kTiledN);
  for (Index i = 0; i < kTiledN; ++i) d[i] = 1.0 + 0.1 * std::sin(static_cast<double>(i));
  return d;
}
}  // namespace

TEST_CASE("dense: the tiled factorisation equals one dpotrf, and stops between tiles", "[solvers]") {
  const DenseSource source(well_conditioned_diagonal());
  const VectorXd b = VectorXd::LinSpaced(kTiledN, -1, 1);
  DenseCholesky untiled(SolverOptions{});
  REQUIRE(untiled.compute(source).ok());

  DenseCholesky tiled(SolverOptions{});
  int polls = 0;
  tiled.set_cancelled([&] { ++polls; return false; });
  REQUIRE(tiled.compute(source).ok());
  // One poll after assembly, then one per trailing block column of each tile: 1 + (8+7+...+1).
  CHECK(polls == 1 + 8 * 9 / 2 + 8);
  const MatrixXd L1 = untiled.factor().triangularView<Eigen::Lower>(),
                 L2 = tiled.factor().triangularView<Eigen::Lower>();
  CHECK((L1 - L2).norm() <= 1e-13 * L1.norm());
  CHECK(std::abs(tiled.log_determinant() - untiled.log_determinant()) <= 1e-12 * std::abs(untiled.log_determinant()));
  const VectorXd x1 = untiled.solve(b), x2 = tiled.solve(b);
  CHECK((x1 - x2).norm() <= 1e-12 * x1.norm());

  // A stop in the middle of the factorisation.
  int seen = 0;
  tiled.set_cancelled([&] { return ++seen == 20; });
  CHECK_THROWS_AS(tiled.compute(source), gpis::Cancelled);
  CHECK(seen == 20);
  CHECK_FALSE(tiled.summary().ok());
  CHECK_THROWS_AS(tiled.solve(b), gpis::Error);
}

TEST_CASE("dense: a matrix that is not positive definite in a late tile names the same minor", "[solvers]") {
  // Row 4300's diagonal term is -0.5: its diagonal stays positive (0.3), but the other rows
  // explain its rank-3 part almost exactly, so its pivot is about -0.5: the 4301st leading minor.
  VectorXd d = well_conditioned_diagonal();
  d[4300] = -0.5;
  const DenseSource source(d);
  SolverOptions options;
  options.jitter_max = options.jitter_initial;  // one escalation step, then the failure
  DenseCholesky untiled(options), tiled(options);
  tiled.set_cancelled([] { return false; });
  const auto s1 = untiled.compute(source);
  const auto s2 = tiled.compute(source);
  CHECK_FALSE(s1.ok());
  CHECK(s2.termination == s1.termination);
  CHECK(s2.jitter_attempts == s1.jitter_attempts);
  CHECK(s2.message == s1.message);
  CHECK_THAT(s2.message, Catch::Contains("leading minor 4301 of " + std::to_string(kTiledN)));
}
