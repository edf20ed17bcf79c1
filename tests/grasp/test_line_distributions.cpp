// Everything along a line from a real fitted GP (the bundled circle, top half
// unobserved) against joint Monte Carlo; bad input.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "gpis/grasp/line_distributions.h"
#include "grasp/real_gp.h"

using namespace gpis::grasp;

namespace {
Workspace frame() {
  Workspace w;
  w.lower = Eigen::Vector2d(1.0, 1.0);
  w.upper = Eigen::Vector2d(25.0, 25.0);
  return w;
}
LineOfAction line(double x, double y, double dx, double dy) {
  LineOfAction l;
  l.start = Eigen::Vector2d(x, y);
  l.direction = Eigen::Vector2d(dx, dy);
  return l;
}
}  // namespace

TEST_CASE("line distributions of a real GP agree with Monte Carlo", "[line]") {
  // Observed rows y <= 14 only: the top of the disc (y up to 20) is uncertain.
  const auto gp = realgp::circle_gp(0.05, 2.0, 14);
  LineDistributionOptions o;
  o.T = 60;
  o.contact.points_per_shift = 2048;
  o.paper_formula = true;
  for (const auto& l : {line(13.0, 25.0, 0.0, -1.0), line(1.0, 17.0, 1.0, 0.0)}) {
    const LineDistributions d = line_distributions(gp, l, frame(), o);
    REQUIRE(d.has_contact);
    REQUIRE(d.has_paper);
    CHECK(d.max_f_variance > 1e-3);  // a genuinely uncertain line
    CHECK(d.contact.probability.sum() + d.contact.p_miss == Approx(1.0).margin(1e-9));
    const Eigen::Index N = 200000;
    const LineValidation v = validate_line_distributions(d, N, 17);
    // Contact: per bin, 4.5 binomial standard errors sqrt(p(1-p)/N) plus 4.5
    // QMC standard errors of the analytic value (|z| > 4.5 has probability ~7e-6 per bin).
    const Eigen::VectorXd exact = with_miss_bin(d.contact.probability, d.contact.p_miss);
    const Eigen::VectorXd se = with_miss_bin(d.contact.std_error, d.contact.p_miss_std_error);
    for (Eigen::Index k = 0; k < exact.size(); ++k) {
      const double p = exact(k);
      // Bins below 1e-4 are left to the TV check: there the QMC standard error
      // understates the error of the SOV weights (weight degeneracy; a known limitation).
      if (p < 1e-4) continue;
      CHECK(std::abs(v.contact_histogram(k) - p) <=
            4.5 * (std::sqrt(std::max(p * (1 - p), 1e-12) / N) + se(k)) + 1e-6);
    }
    // The TV of an N-sample histogram from its law is at most 1/2 sum_b sqrt(p_b / N)
    // in expectation (Jensen); 3x that plus the QMC error is a loose but derived bound.
    const double tv_noise = 0.5 * exact.cwiseSqrt().sum() / std::sqrt(double(N));
    CHECK(v.contact_exact.total_variation <= 3.0 * tv_noise + 4.5 * se.sum());
    // 3a misses the slope factor: it is further from Monte Carlo than 3b.
    CHECK(v.contact_paper.total_variation > v.contact_exact.total_variation);
    // Normals (first-crossing moment matching) vs the sampled normals: closer than
    // conditioning on f_k = 0 alone. (The must-reach KL <= 0.01 is a benchmark
    // criterion: libgrasp/bench/bench_table1.cpp reports it per line, docs/table1.md.)
    REQUIRE(v.has_normals);
    INFO("start " << l.start.transpose() << ": normal TV " << v.normals.total_variation << " paper KL " << v.normals.paper_kl << " contact TV " << v.contact_exact.total_variation << " 3a TV " << v.contact_paper.total_variation);
    LineDistributionOptions o0 = o;
    o0.normal_model = NormalModel::OnZeroValue;
    o0.paper_formula = false;
    const LineDistributions d0 = line_distributions(gp, l, frame(), o0);
    const Divergence dv0 = compare_distributions(d0.normals.probability, v.normal_histogram);
    CHECK(v.normals.total_variation <= dv0.total_variation);
    // Grasp parameters: finite, deviation non-negative, n_bar unit.
    CHECK(d.contact_parameters.mean.allFinite());
    CHECK(d.contact_parameters.expected_deviation >= 0.0);
    REQUIRE(d.has_normal_parameters);
    CHECK(d.normal_parameters.mean_direction.norm() == Approx(1.0));
  }
}

TEST_CASE("line distributions reject bad lines", "[line]") {
  const auto gp = realgp::circle_gp(0.05);
  LineDistributionOptions o;
  o.paper_formula = false;
  o.T = 20;
  CHECK_THROWS_AS(line_distributions(gp, line(0.0, 13.0, 1.0, 0.0), frame(), o), gpis::Error);  // outside
  CHECK_THROWS_AS(line_distributions(gp, line(5.0, 13.0, 0.0, 0.0), frame(), o), gpis::Error);  // zero
  CHECK_THROWS_AS(line_distributions(gp, line(25.0, 13.0, 1.0, 0.0), frame(), o), gpis::Error);  // zero length
  o.T = 1;
  CHECK_THROWS_AS(line_distributions(gp, line(5.0, 13.0, 1.0, 0.0), frame(), o), gpis::Error);
  // A line that misses the disc: P(miss) ~ 1, finite, reported.
  o.T = 30;
  const LineDistributions d = line_distributions(gp, line(1.0, 2.0, 1.0, 0.0), frame(), o);
  CHECK(d.contact.p_miss > 0.99);
  CHECK(d.contact.probability.allFinite());
}
