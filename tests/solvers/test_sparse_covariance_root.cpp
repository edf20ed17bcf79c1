// SparseCovarianceRoot: R R^T equals the covariance it factorised, exactly to round-off, and the
// failures say what was wrong.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <random>
#include <vector>

#include "gpis/error.h"
#include "gpis/solvers/sparse_covariance_root.h"

using gpis::solvers::SparseCovarianceRoot;
using Eigen::Index;
using Eigen::MatrixXd;

namespace {

// A banded SPD matrix with random off-band entries (diagonally dominant), its lower triangle.
Eigen::SparseMatrix<double> random_spd_lower(Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<Index> pick(0, n - 1);
  MatrixXd A = MatrixXd::Zero(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = std::max<Index>(0, i - 3); j < i; ++j) A(i, j) = A(j, i) = u(rng);
  for (int e = 0; e < 3 * static_cast<int>(n); ++e) {
    const Index i = pick(rng), j = pick(rng);
    if (i != j) A(i, j) = A(j, i) = 0.3 * u(rng);
  }
  for (Index i = 0; i < n; ++i) A(i, i) = A.row(i).cwiseAbs().sum() + 0.5;
  return MatrixXd(A.triangularView<Eigen::Lower>()).sparseView();
}

}  // namespace

TEST_CASE("sparse covariance root: R R^T is the covariance", "[sparse_covariance_root]") {
  const Index n = 200;
  const auto lower = random_spd_lower(n, 3);
  SparseCovarianceRoot root;
  REQUIRE(root.compute(lower) == Eigen::Success);
  CHECK(root.size() == n);
  CHECK(root.factor_entries() >= static_cast<double>(lower.nonZeros()));
  const MatrixXd R = root.multiply(MatrixXd::Identity(n, n));
  const MatrixXd A = MatrixXd(lower).selfadjointView<Eigen::Lower>();
  CHECK((R * R.transpose() - A).cwiseAbs().maxCoeff() <= 1e-12 * A.cwiseAbs().maxCoeff());
  // Columns multiply independently: a block of Z gives the whole's columns, to round-off (BLAS may
  // block a narrower product differently; sample_joint therefore fixes its column blocks).
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  MatrixXd Z(n, 10);
  for (Index i = 0; i < Z.size(); ++i) Z.data()[i] = normal(rng);
  const MatrixXd whole = root.multiply(Z);
  CHECK((root.multiply(Z.rightCols(4)) - whole.rightCols(4)).cwiseAbs().maxCoeff() <= 1e-14 * whole.cwiseAbs().maxCoeff());
  CHECK((whole - R * Z).cwiseAbs().maxCoeff() <= 1e-12 * whole.cwiseAbs().maxCoeff());
}

TEST_CASE("sparse covariance root: not positive definite and bad sizes", "[sparse_covariance_root]") {
  auto lower = random_spd_lower(50, 4);
  lower.coeffRef(20, 20) = -1.0;
  SparseCovarianceRoot root;
  CHECK(root.compute(lower) == Eigen::NumericalIssue);
  CHECK_THAT(root.message(), Catch::Contains("not positive definite"));
  CHECK_THROWS_WITH(root.multiply(MatrixXd::Identity(50, 50)), Catch::Contains("before a successful compute"));
  CHECK(root.compute(Eigen::SparseMatrix<double>(3, 4)) == Eigen::InvalidInput);
  REQUIRE(root.compute(random_spd_lower(30, 5)) == Eigen::Success);
  CHECK_THROWS_AS(root.multiply(MatrixXd::Identity(29, 29)), gpis::Error);
}
