// KL, the paper's symmetrised KL and total variation on closed-form examples.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "gpis/grasp/divergence.h"

using namespace gpis::grasp;

TEST_CASE("divergences on closed-form examples", "[divergence]") {
  const Eigen::Vector2d p(0.5, 0.5), q(0.25, 0.75);
  const double kl_pq = 0.5 * std::log(2.0) + 0.5 * std::log(0.5 / 0.75);
  const double kl_qp = 0.25 * std::log(0.5) + 0.75 * std::log(1.5);
  CHECK(kl_divergence(p, q) == Approx(kl_pq));
  CHECK(paper_kl_divergence(p, q) == Approx(0.5 * (kl_pq + kl_qp)));
  CHECK(total_variation(p, q) == Approx(0.25));
  // Unnormalised input is normalised first.
  CHECK(kl_divergence(4.0 * p, 2.0 * q) == Approx(kl_pq));
  CHECK(kl_divergence(p, p) == 0.0);
}

TEST_CASE("zero bins: plain KL infinite, paper KL over the common support", "[divergence]") {
  const Eigen::Vector3d p(0.5, 0.5, 0.0), q(0.5, 0.25, 0.25);
  const Divergence d = compare_distributions(p, q);
  CHECK_FALSE(d.kl_pq_infinite);
  CHECK(d.kl_pq == Approx(0.5 * std::log(2.0)));
  CHECK(d.kl_qp_infinite);
  CHECK(std::isinf(d.kl_qp));
  // Common bins 0 and 1: 1/2 [ (0.5 ln 2) + (0.25 ln 0.5) ] (no renormalisation).
  CHECK(d.paper_kl == Approx(0.5 * (0.5 * std::log(2.0) + 0.25 * std::log(0.5))));
  CHECK(d.common_bins == 2);
  CHECK(d.total_variation == Approx(0.25));
}

TEST_CASE("divergence input errors", "[divergence]") {
  CHECK_THROWS_AS(kl_divergence(Eigen::Vector2d(1, 0), Eigen::Vector3d(1, 0, 0)), gpis::Error);
  CHECK_THROWS_AS(kl_divergence(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)), gpis::Error);
  CHECK_THROWS_AS(total_variation(Eigen::Vector2d(-1, 2), Eigen::Vector2d(1, 0)), gpis::Error);
}
