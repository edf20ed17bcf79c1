// gram_of_columns: V^T V by dsyrk against Eigen's product.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>

#include "gpis/solvers/gram.h"

using Eigen::Index;
using Eigen::MatrixXd;

TEST_CASE("gram_of_columns equals V^T V, symmetric, and is empty for no rows or columns", "[solvers]") {
  MatrixXd V(300, 37);
  for (Index i = 0; i < V.size(); ++i) V.data()[i] = std::sin(0.37 * static_cast<double>(i)) + 0.1;
  const MatrixXd Q = gpis::solvers::gram_of_columns(V), ref = V.transpose() * V;
  CHECK((Q - ref).cwiseAbs().maxCoeff() <= 1e-12 * ref.cwiseAbs().maxCoeff());
  CHECK(Q == Q.transpose());
  CHECK(gpis::solvers::gram_of_columns(MatrixXd(0, 4)) == MatrixXd::Zero(4, 4));
  CHECK(gpis::solvers::gram_of_columns(MatrixXd(5, 0)).size() == 0);
}
