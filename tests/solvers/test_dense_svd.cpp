// right_singular_basis: dgesvd against Eigen's JacobiSVD and the defining identities.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "gpis/error.h"
#include "gpis/solvers/dense_svd.h"

using Eigen::MatrixXd;

TEST_CASE("right_singular_basis: JacobiSVD's singular values, an orthogonal V with |A v_j| = s_j", "[solvers]") {
  std::srand(11);
  const std::vector<std::pair<int, int>> sizes = {{25, 24}, {25, 74}, {12, 35}, {50, 20}, {1, 5}, {6, 1}};
  for (const auto& [m, n] : sizes) {
    MatrixXd A = MatrixXd::Random(m, n);
    for (int j = 0; j < n; ++j) A.col(j) *= std::pow(0.6, j);  // graded, as a kernel factor's columns
    const auto svd = gpis::solvers::right_singular_basis(A);
    const Eigen::JacobiSVD<MatrixXd> ref(A);
    const Eigen::Index k = std::min(m, n);
    REQUIRE(svd.singular_values.size() == k);
    REQUIRE(svd.V.rows() == n);
    REQUIRE(svd.V.cols() == n);
    const double s0 = ref.singularValues()(0);
    CHECK((svd.singular_values - ref.singularValues()).cwiseAbs().maxCoeff() <= 1e-13 * s0);
    for (Eigen::Index j = 1; j < k; ++j) CHECK(svd.singular_values(j) <= svd.singular_values(j - 1));
    CHECK((svd.V.transpose() * svd.V - MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff() <= 1e-13);
    const MatrixXd AV = A * svd.V;
    for (Eigen::Index j = 0; j < n; ++j) {
      const double s = j < k ? svd.singular_values(j) : 0.0;  // columns past min(m, n) span A's null space
      CHECK(std::abs(AV.col(j).norm() - s) <= 1e-13 * s0);
    }
  }
}

TEST_CASE("right_singular_basis: empty input gives an identity V, non-finite entries a Usage error", "[solvers]") {
  const auto empty = gpis::solvers::right_singular_basis(MatrixXd(0, 3));
  CHECK(empty.singular_values.size() == 0);
  CHECK(empty.V.isIdentity(0.0));
  MatrixXd A = MatrixXd::Ones(3, 2);
  A(1, 1) = std::numeric_limits<double>::quiet_NaN();
  try {
    (void)gpis::solvers::right_singular_basis(A);
    FAIL("no error");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Usage);
    CHECK_THAT(std::string(e.what()), Catch::Contains("non-finite"));
  }
}
