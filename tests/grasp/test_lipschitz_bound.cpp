// The Lipschitz bound on the grasp quality (Sec. VI.A–B, D; Theorem 3).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "gpis/grasp/lipschitz_bound.h"
#include "grasp/grasp_fixtures.h"

using gpis::grasp::ContactBoundForm;
using gpis::grasp::ContactDeviation;
using gpis::grasp::Grasp;

using grasp_fixtures::antipodal_box;
using grasp_fixtures::random_unit;
using grasp_fixtures::vec;

namespace {

// Contacts at distance 0.2..1.2 from a random centre of mass, roughly inward normals.
Grasp random_grasp(std::mt19937_64& rng, int dim, int contacts) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Grasp g;
  g.dim = dim;
  g.center_of_mass = 0.3 * random_unit(rng, dim);
  for (int i = 0; i < contacts; ++i) {
    const Eigen::VectorXd direction = random_unit(rng, dim);
    g.contacts.push_back(g.center_of_mass + (0.2 + unit(rng)) * direction);
    g.normals.push_back((-direction + 0.6 * random_unit(rng, dim)).normalized());
  }
  g.friction = 0.1 + 1.9 * unit(rng);
  return g;
}

// A nearby grasp: contacts, normals and centre of mass moved by up to `size`.
Grasp perturbed(std::mt19937_64& rng, const Grasp& g, double size, bool move_normals = true) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Grasp h = g;
  for (int i = 0; i < g.num_contacts(); ++i) {
    h.contacts[i] += size * unit(rng) * random_unit(rng, g.dim);
    if (move_normals)
      h.normals[i] = (g.normals[i] + size * unit(rng) * random_unit(rng, g.dim)).normalized();
  }
  h.center_of_mass += 0.5 * size * unit(rng) * random_unit(rng, g.dim);
  return h;
}

// The sharper per-contact form of the bound: max_i (1 + tau)(|Δn_i|(1 + |r_i|) + |Δr_i|).
double per_contact_bound(const Grasp& g, const Grasp& h) {
  double bound = 0.0;
  for (int i = 0; i < g.num_contacts(); ++i) {
    const Eigen::VectorXd r = g.contacts[i] - g.center_of_mass;
    const Eigen::VectorXd r2 = h.contacts[i] - h.center_of_mass;
    bound = std::max(bound, (1.0 + g.friction) * ((g.normals[i] - h.normals[i]).norm() *
                                                      (1.0 + r.norm()) +
                                                  (r - r2).norm()));
  }
  return bound;
}

}  // namespace

TEST_CASE("Lipschitz constant and grasp distance: closed forms", "[grasp][lipschitz]") {
  CHECK(gpis::grasp::lipschitz_constant(0.5, 2.0) == Approx(1.5 * 3.0));  // (1+tau)(1+r)
  CHECK(gpis::grasp::lipschitz_constant(0.5, 2.0, 0.25) == Approx(1.5 * 1.5));
  CHECK(gpis::grasp::lipschitz_constant(0.5, 0.0, 3.0) == Approx(1.5 * 3.0));  // max(1+sr, s)
  const Grasp g = antipodal_box(0.5, 0.5);
  CHECK(gpis::grasp::grasp_radius(g) == Approx(0.5));
  Grasp h = g;
  h.contacts[0] = vec({-0.5, 0.3});                 // |Δr_0| = 0.3
  h.normals[1] = vec({0.0, 1.0});                   // |Δn_1| = |(-1,0) - (0,1)| = sqrt 2
  CHECK(gpis::grasp::grasp_distance(g, h) == Approx(0.3 + std::sqrt(2.0)));
  CHECK(gpis::grasp::grasp_distance(h, g) == Approx(0.3 + std::sqrt(2.0)));
  CHECK(gpis::grasp::grasp_distance(g, g) == 0.0);
  // Moving every contact and z together is no change (Theorem 3: q is translation invariant).
  Grasp shifted = g;
  for (auto& c : shifted.contacts) c += vec({2.0, -1.0});
  shifted.center_of_mass += vec({2.0, -1.0});
  CHECK(gpis::grasp::grasp_distance(g, shifted) == Approx(0.0).margin(1e-15));
  CHECK(gpis::grasp::ferrari_canny(shifted).quality ==
        Approx(gpis::grasp::ferrari_canny(g).quality).epsilon(1e-12));
}

TEST_CASE("Lipschitz inequality |q(g) - q(g')| <= L d(g, g') in 2-D", "[grasp][lipschitz]") {
  // 2-D: the 2-edge cone is exact, so q is the Ferrari–Canny value itself.
  std::mt19937_64 rng(31);
  const int pairs = 4000;
  for (int trial = 0; trial < pairs; ++trial) {
    const Grasp g = random_grasp(rng, 2, 2 + trial % 3);
    const Grasp h = perturbed(rng, g, trial % 2 == 0 ? 0.02 : 0.3);
    const double change = std::abs(gpis::grasp::ferrari_canny(g).quality -
                                   gpis::grasp::ferrari_canny(h).quality);
    const double radius = std::max(gpis::grasp::grasp_radius(g), gpis::grasp::grasp_radius(h));
    const double lipschitz = gpis::grasp::lipschitz_constant(g.friction, radius);
    INFO("trial " << trial);
    CHECK(change <= lipschitz * gpis::grasp::grasp_distance(g, h) + 1e-12);
    CHECK(change <= per_contact_bound(g, h) + 1e-12);
  }
  // (How close the bound gets is checked in the contact-only test below.)
}

TEST_CASE("Lipschitz inequality in 3-D with the exact circular-cone q", "[grasp][lipschitz][heavy]") {
  // The exact minimiser returns an upper bound on q; Theorem 1's sandwich test shows it
  // is at the global minimum for such grasps, so no slack beyond rounding is allowed.
  std::mt19937_64 rng(37);
  for (int trial = 0; trial < 12; ++trial) {
    const Grasp g = random_grasp(rng, 3, 3 + trial % 2);
    const Grasp h = perturbed(rng, g, trial % 2 == 0 ? 0.05 : 0.3);
    const double change = std::abs(gpis::grasp::exact_quality(g).quality -
                                   gpis::grasp::exact_quality(h).quality);
    const double radius = std::max(gpis::grasp::grasp_radius(g), gpis::grasp::grasp_radius(h));
    INFO("trial " << trial << " change " << change);
    CHECK(change <= gpis::grasp::lipschitz_constant(g.friction, radius) *
                            gpis::grasp::grasp_distance(g, h) + 1e-9);
    CHECK(change <= per_contact_bound(g, h) + 1e-9);
  }
}

TEST_CASE("The draft's eq. 22 (no (1+tau) on the contact term) is not a bound",
          "[grasp][lipschitz]") {
  // Move only the contacts (normals fixed): the derived b_i = (1+tau)|Δc_i| holds on every
  // pair, while the draft's b_i = |Δc_i| fails on some (found by a seeded search; with
  // large friction the measured ratio |Δq| / max|Δc_i| reaches about 3).
  std::mt19937_64 rng(5);
  int paper_violations = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    Grasp g = random_grasp(rng, 2, 2 + trial % 2);
    g.friction = 2.0 + g.friction / 2.0;  // 2..3
    const Grasp h = perturbed(rng, g, 0.05, /*move_normals=*/false);
    std::vector<ContactDeviation> deviations;
    for (int i = 0; i < g.num_contacts(); ++i)
      deviations.push_back({((h.contacts[i] - h.center_of_mass) -
                             (g.contacts[i] - g.center_of_mass)).norm(), 0.0});
    const double change = std::abs(gpis::grasp::ferrari_canny(g).quality -
                                   gpis::grasp::ferrari_canny(h).quality);
    const auto derived = gpis::grasp::contact_bounds(g, deviations);
    const auto paper = gpis::grasp::contact_bounds(g, deviations, 1.0, ContactBoundForm::PaperEq22);
    CHECK(change <= *std::max_element(derived.begin(), derived.end()) + 1e-12);
    if (change > *std::max_element(paper.begin(), paper.end()) + 1e-12) ++paper_violations;
  }
  CHECK(paper_violations > 0);
}

TEST_CASE("lipschitz_bound on the antipodal box: hand-computed b, Q_l and the normalised form",
          "[grasp][lipschitz]") {
  const double a = 0.5, mu = 0.5;
  const Grasp g = antipodal_box(a, mu);
  const std::vector<ContactDeviation> deviations{{0.1, 0.2}, {0.05, 0.3}};
  const auto result = gpis::grasp::lipschitz_bound(g, deviations);
  // Q = mu / sqrt(mu² + 5) (test_ferrari_canny); |r̄_i| = 1/2.
  const double q = mu / std::sqrt(mu * mu + 5.0);
  const double b0 = 1.5 * (0.2 * 1.5 + 0.1), b1 = 1.5 * (0.3 * 1.5 + 0.05);
  REQUIRE(result.contact_bounds.size() == 2);
  CHECK(result.contact_bounds[0] == Approx(b0));
  CHECK(result.contact_bounds[1] == Approx(b1));
  CHECK(result.bound == Approx(std::max(b0, b1)));
  CHECK(result.expected_quality.quality == Approx(q).epsilon(1e-12));
  CHECK(result.lower_quality == Approx(q - std::max(b0, b1)));
  // Normalisation: Q / sqrt(1 + tau²) and b / ((1 + tau)(2 (1 + r̄) + 2 r̄)), r̄ = 1/2.
  CHECK(result.quality_scale == Approx(std::sqrt(1.25)));
  CHECK(result.bound_scale == Approx(1.5 * (2.0 * 1.5 + 1.0)));
  CHECK(result.normalised_quality == Approx(q / std::sqrt(1.25)));
  CHECK(result.normalised_bound == Approx(std::max(b0, b1) / 6.0));
  CHECK(result.normalised_lower_quality ==
        Approx(q / std::sqrt(1.25) - std::max(b0, b1) / 6.0));
  // The draft's form: (1 + tau)|Δn|(1 + |r̄|) + |Δc|.
  gpis::grasp::LipschitzBoundOptions paper;
  paper.form = ContactBoundForm::PaperEq22;
  const auto draft = gpis::grasp::lipschitz_bound(g, deviations, paper);
  CHECK(draft.contact_bounds[0] == Approx(1.5 * 0.2 * 1.5 + 0.1));
  CHECK(draft.contact_bounds[1] == Approx(1.5 * 0.3 * 1.5 + 0.05));
}

TEST_CASE("Lipschitz bound: invalid input is a clear error, never NaN", "[grasp][lipschitz]") {
  using gpis::Error;
  CHECK_THROWS_AS(gpis::grasp::lipschitz_constant(0.0, 1.0), Error);
  CHECK_THROWS_AS(gpis::grasp::lipschitz_constant(-1.0, 1.0), Error);
  CHECK_THROWS_AS(gpis::grasp::lipschitz_constant(0.5, -1.0), Error);
  CHECK_THROWS_AS(gpis::grasp::lipschitz_constant(0.5, std::nan("")), Error);
  CHECK_THROWS_AS(gpis::grasp::lipschitz_constant(0.5, 1.0, 0.0), Error);
  const Grasp g = antipodal_box(0.5, 0.5);
  CHECK_THROWS_AS(gpis::grasp::lipschitz_bound(g, {{0.1, 0.1}}), Error);  // one deviation for two
  CHECK_THROWS_AS(gpis::grasp::lipschitz_bound(g, {{0.1, -0.1}, {0.1, 0.1}}), Error);
  CHECK_THROWS_AS(gpis::grasp::lipschitz_bound(g, {{std::nan(""), 0.1}, {0.1, 0.1}}), Error);
  Grasp frictionless = g;
  frictionless.friction = 0.0;
  CHECK_THROWS_AS(gpis::grasp::lipschitz_bound(frictionless, {{0.1, 0.1}, {0.1, 0.1}}), Error);
  Grasp three = g;
  three.dim = 3;
  CHECK_THROWS_AS(gpis::grasp::grasp_distance(g, three), Error);
  // A degenerate expected grasp (all normals parallel) gives finite numbers: Q = -1.
  Grasp parallel = g;
  parallel.normals[1] = vec({1.0, 0.0});
  const auto result = gpis::grasp::lipschitz_bound(parallel, {{0.1, 0.1}, {0.1, 0.1}});
  CHECK(result.expected_quality.status == "degenerate");
  CHECK(result.lower_quality == Approx(-1.0 - result.bound));
  CHECK(std::isfinite(result.normalised_lower_quality));
}

TEST_CASE("Soft fingers: the bound gains s gamma |Δn_i| and holds with the exact q",
          "[grasp][lipschitz][soft_finger][heavy]") {
  // eq. 20 plus the torsion term s gamma |<b, n_i>| (grasp.h), which changes by at most
  // s gamma |Δn_i| for |b| <= 1.
  std::mt19937_64 rng(41);
  for (int trial = 0; trial < 6; ++trial) {
    Grasp g = random_grasp(rng, 3, 2 + trial % 2);
    g.torsion = 0.05 + 0.1 * trial;
    const Grasp h = perturbed(rng, g, 0.1);
    std::vector<ContactDeviation> deviations;
    double expected_bound = 0.0;
    for (int i = 0; i < g.num_contacts(); ++i) {
      const double dn = (g.normals[i] - h.normals[i]).norm();
      const double dr = ((g.contacts[i] - g.center_of_mass) - (h.contacts[i] - h.center_of_mass)).norm();
      deviations.push_back({dr, dn});
      const double r = (g.contacts[i] - g.center_of_mass).norm();
      const double bi = (1.0 + g.friction) * (dn * (1.0 + r) + dr) + g.torsion * dn;
      expected_bound = std::max(expected_bound, bi);
    }
    const auto bounds = gpis::grasp::contact_bounds(g, deviations);
    CHECK(*std::max_element(bounds.begin(), bounds.end()) == Approx(expected_bound).epsilon(1e-13));
    const double change = std::abs(gpis::grasp::exact_quality(g).quality - gpis::grasp::exact_quality(h).quality);
    INFO("trial " << trial << " change " << change << " bound " << expected_bound);
    CHECK(change <= expected_bound + 1e-9);
  }
}
