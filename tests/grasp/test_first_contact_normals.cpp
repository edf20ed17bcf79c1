// The normal at the first contact (first_contact_normals.h): the conditional pass's
// exact-given-the-lattice-point bin probabilities against brute-force sampling of the
// whole joint (the tests' own eigen-decomposition sampler) in 2-D and 3-D, against the
// projected-normal quadrature when the gradient is independent of f, and its
// determinism and input checks.
#include <catch2/catch.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "gpis/error.h"
#include "gpis/grasp/first_contact_normals.h"
#include "grasp/synthetic_joint.h"

using namespace gpis::grasp;

namespace {
// Brute force: first index with f <= 0 per sample, its inward normal binned.
struct Sampled {
  Eigen::VectorXd first;   // T + 1 (last: miss)
  Eigen::VectorXd normal;  // bins, normalised over the contacts
  double contacts = 0.0;
};
Sampled brute_force(const gpis::gp::JointPrediction& J, const DirectionBins& bins, Eigen::Index N,
                    std::uint64_t seed) {
  const Eigen::Index T = J.T;
  const int dim = J.dim;
  const Eigen::MatrixXd X = synthetic::sample(J.mean, J.cov, N, seed);
  Sampled out;
  out.first = Eigen::VectorXd::Zero(T + 1);
  out.normal = Eigen::VectorXd::Zero(bins.size());
  for (Eigen::Index j = 0; j < N; ++j) {
    Eigen::Index k = 0;
    while (k < T && X(k, j) > 0.0) ++k;
    out.first(k) += 1.0;
    if (k == T) continue;
    const Eigen::VectorXd n = -X.col(j).segment(T + k * dim, dim);
    out.normal(bins.bin_of(n)) += 1.0;
    out.contacts += 1.0;
  }
  out.first /= static_cast<double>(N);
  out.normal /= out.contacts;
  return out;
}

void check_against_sampling(const gpis::gp::JointPrediction& J, const DirectionBins& bins, Eigen::Index N,
                            std::int64_t points, NormalIntegration integration = NormalIntegration::Automatic) {
  ContactOptions opt;
  opt.points_per_shift = points;
  opt.threads = 2;
  const FirstContactNormals r = conditional_first_contact_normals(J, bins, opt, integration);
  const Eigen::VectorXd& p = r.normals.probability;
  REQUIRE(p.size() == bins.size());
  CHECK(p.allFinite());
  CHECK((p.array() >= 0.0).all());
  CHECK(p.sum() == Approx(1.0).epsilon(1e-12));
  CHECK(r.contact.probability.sum() + r.contact.p_miss == Approx(1.0).epsilon(1e-12));
  // bin_mean holds mass x unit vectors: its norm per bin is at most the bin's mass.
  for (Eigen::Index b = 0; b < p.size(); ++b) CHECK(r.normals.bin_mean.col(b).norm() <= p(b) * (1 + 1e-12) + 1e-15);
  const Sampled s = brute_force(J, bins, N, 11);
  // Tolerance: 4.5 binomial standard errors of the sampled bin plus 4.5 lattice standard
  // errors of the estimate (a 4.5-sigma excursion has probability < 7e-6 per bin), plus
  // 4 samples' worth for the far-tail bins where the normal approximation of a count fails
  // (Poisson: with a mean <= 0.05 samples, 4 or more has probability < 3e-7).
  for (Eigen::Index b = 0; b < p.size(); ++b) {
    const double se_mc = std::sqrt(std::max(p(b) * (1.0 - p(b)), 1e-12) / s.contacts);
    INFO("bin " << b << " analytic " << p(b) << " +- " << r.normal_std_error(b) << " sampled " << s.normal(b));
    CHECK(std::abs(p(b) - s.normal(b)) <= 4.5 * (se_mc + r.normal_std_error(b)) + 4.0 / s.contacts);
  }
  for (Eigen::Index k = 0; k <= J.T; ++k) {
    const double q = k < J.T ? r.contact.probability(k) : r.contact.p_miss;
    const double se = k < J.T ? r.contact.std_error(k) : r.contact.p_miss_std_error;
    const double se_mc = std::sqrt(std::max(q * (1.0 - q), 1e-12) / static_cast<double>(N));
    INFO("k " << k << " analytic " << q << " +- " << se << " sampled " << s.first(k));
    CHECK(std::abs(q - s.first(k)) <= 4.5 * (se_mc + se) + 4.0 / static_cast<double>(N));
  }
}
// Disc of radius 0.4 at (1, 0.1) (sigma_f^2 = 0.04, l = 0.3); the line runs from (0, y0) along +x
// over [0, 2] in T points.
gpis::gp::JointPrediction normals_disc_line(Eigen::Index T, double y0 = 0.0, double s2 = 0.04) {
  return synthetic::se_joint(synthetic::line_points(Eigen::Vector2d(0.0, y0), Eigen::Vector2d(1.0, 0.0), 2.0, T),
                             s2, 0.3, Eigen::Vector2d(1.0, 0.1), 0.4);
}
// The ball of radius 0.4 at (1, 0.1, -0.05) (sigma_f^2 = 0.04, l = 0.35) and an oblique line of 30
// points past its centre, whose normals spread.
gpis::gp::JointPrediction oblique_ball_line() {
  return synthetic::se_joint(
      synthetic::line_points(Eigen::Vector3d(0.0, 0.3, 0.2), Eigen::Vector3d(1.0, -0.1, -0.15).normalized(), 2.0, 30),
      0.04, 0.35, Eigen::Vector3d(1.0, 0.1, -0.05), 0.4);
}
}  // namespace

TEST_CASE("conditional first-contact normals match brute-force sampling on S^1", "[normals]") {
  const auto J = normals_disc_line(40);
  DirectionBins bins;
  bins.dim = 2;
  bins.n_angle = 36;
  check_against_sampling(J, bins, 300000, 4096);
}

TEST_CASE("conditional first-contact normals match brute-force sampling on S^2", "[normals]") {
  // Ball of radius 0.4 at (1, 0.1, -0.05), line from the origin along +x.
  const auto J = synthetic::se_joint(
      synthetic::line_points(Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(1.0, 0.0, 0.0), 2.0, 24), 0.04,
      0.35, Eigen::Vector3d(1.0, 0.1, -0.05), 0.4);
  DirectionBins bins;
  bins.dim = 3;
  bins.n_polar = 6;
  bins.n_azimuth = 12;
  SECTION("the gradient noise integrated by strata (the default)") { check_against_sampling(J, bins, 200000, 1024); }
  SECTION("arcs over the whole factor") { check_against_sampling(J, bins, 200000, 4096, NormalIntegration::Arcs); }
  SECTION("8 points, so that f leaves the gradient's noise full rank") {
    const auto sparse = synthetic::se_joint(
        synthetic::line_points(Eigen::Vector3d(0.0, 0.02, 0.0), Eigen::Vector3d(1.0, 0.0, 0.0), 2.0, 8), 0.04, 0.35,
        Eigen::Vector3d(1.0, 0.1, -0.05), 0.4);
    check_against_sampling(sparse, bins, 200000, 1024);
  }
  SECTION("an oblique line off the centre, with a spread normal") {
    check_against_sampling(oblique_ball_line(), bins, 200000, 1024);
  }
}

TEST_CASE("with the gradient independent of f the normal is the projected normal", "[normals]") {
  // One point: f ~ N(-0.2, 0.09), g ~ N((0.8, -0.3), [[0.2, 0.05], [0.05, 0.1]]), cov(f, g) = 0.
  // P(first = 0) = Phi(0.2 / 0.3) and the normal given contact is PN(-mu_g, Sigma_g), whose
  // bin masses inward_normal_distribution computes by its own quadrature.
  gpis::gp::JointPrediction J;
  J.dim = 2;
  J.T = 1;
  J.with_gradient = true;
  J.mean = Eigen::Vector3d(-0.2, 0.8, -0.3);
  J.cov = Eigen::Matrix3d::Zero();
  J.cov(0, 0) = 0.09;
  J.cov.bottomRightCorner(2, 2) << 0.2, 0.05, 0.05, 0.1;
  DirectionBins bins;
  bins.dim = 2;
  bins.n_angle = 24;
  GaussianVector g;
  g.mean = J.mean.tail(2);
  g.cov = J.cov.bottomRightCorner(2, 2);
  const NormalDistribution exact = inward_normal_distribution(g, bins);
  ContactOptions opt;
  opt.points_per_shift = 16384;
  const FirstContactNormals r = conditional_first_contact_normals(J, bins, opt, NormalIntegration::Arcs);
  CHECK(r.contact.probability(0) == Approx(normal_cdf(0.2 / 0.3)).epsilon(1e-9));
  for (Eigen::Index b = 0; b < bins.size(); ++b) {
    INFO("bin " << b << " pass " << r.normals.probability(b) << " +- " << r.normal_std_error(b) << " quadrature "
                << exact.probability(b));
    CHECK(std::abs(r.normals.probability(b) - exact.probability(b)) <= 4.5 * r.normal_std_error(b) + 1e-6);
  }
  // The 2-D default integrates the gradient given f in closed form: independent of f here, every
  // node gives PN(-mu_g, Sigma_g) itself, to the wedge quadrature's error (two independent routes),
  // for a spread Gaussian (whitened |nu| ~ 3), concentrated ones (~30, ~300: the t = r sin D
  // route and its Phi-difference case) and a nearly rank-one one (the sweep).
  opt.points_per_shift = 8;
  for (const double scale : {1.0, 1e-2, 1e-4}) {
    for (const bool rank_one : {false, true}) {
      gpis::gp::JointPrediction Js = J;
      Js.cov.bottomRightCorner(2, 2) *= scale;
      if (rank_one) Js.cov.bottomRightCorner(2, 2) << 0.2 * scale, 0.1 * scale, 0.1 * scale, 0.05 * scale * (1 + 1e-8);
      g.cov = Js.cov.bottomRightCorner(2, 2);
      // Rank one (inward_normal_distribution takes a singular covariance as a point mass): x moves
      // on the line -mu + t e, t ~ N(0, sigma^2); a midpoint sum over t with step 1e-5 sigma,
      // each step's mass in the bin of its midpoint (error ~ phi x step / 2 per edge).
      Eigen::VectorXd reference;
      double tolerance = 1e-9;
      if (rank_one) {
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(Eigen::Matrix2d(g.cov));
        const Eigen::Vector2d e = es.eigenvectors().col(1);
        const double sigma = std::sqrt(es.eigenvalues()(1)), dt = 1e-5;
        reference = Eigen::VectorXd::Zero(bins.size());
        for (double t = -10.0 + 0.5 * dt; t < 10.0; t += dt) {
          const Eigen::Vector2d x = -g.mean + sigma * t * e;
          reference(bins.bin_of(x)) += normal_pdf(t) * dt;
        }
        tolerance = 1e-5;
      } else {
        reference = inward_normal_distribution(g, bins).probability;
      }
      const FirstContactNormals w = conditional_first_contact_normals(Js, bins, opt);
      for (Eigen::Index b = 0; b < bins.size(); ++b) {
        INFO("scale " << scale << (rank_one ? " rank one" : "") << " bin " << b << " wedges "
                      << w.normals.probability(b) << " reference " << reference(b));
        CHECK(std::abs(w.normals.probability(b) - reference(b)) <= tolerance);
        CHECK(w.normal_std_error(b) <= 1e-12);
      }
    }
  }
}

TEST_CASE("the normals pass is seeded and independent of the thread count", "[normals]") {
  const auto J = normals_disc_line(30);
  DirectionBins bins;
  ContactOptions opt;
  opt.points_per_shift = 512;
  const FirstContactNormals a = conditional_first_contact_normals(J, bins, opt);
  opt.threads = 2;
  const FirstContactNormals b = conditional_first_contact_normals(J, bins, opt);
  CHECK(a.normals.probability == b.normals.probability);
  CHECK(a.contact.probability == b.contact.probability);
  opt.seed = 2;
  const FirstContactNormals c = conditional_first_contact_normals(J, bins, opt);
  CHECK(c.normals.probability != a.normals.probability);
  {  // 3-D: the strata's uniforms come from each evaluation's own seed, not from a thread's stream
    const auto J3 = oblique_ball_line();
    DirectionBins bins3;
    bins3.dim = 3;
    ContactOptions o3;
    o3.points_per_shift = 128;
    o3.threads = 1;
    const FirstContactNormals one = conditional_first_contact_normals(J3, bins3, o3);
    o3.threads = 2;
    const FirstContactNormals two = conditional_first_contact_normals(J3, bins3, o3);
    CHECK(one.normals.probability == two.normals.probability);
    CHECK(one.normals.bin_mean == two.normals.bin_mean);
    o3.seed = 2;
    CHECK(conditional_first_contact_normals(J3, bins3, o3).normals.probability != one.normals.probability);
  }
}

TEST_CASE("the gradient-noise and arc integrations agree, and the normal budget is adaptive", "[normals]") {
  // Two independent routes to the same distribution on an axis-parallel line (whose gradient
  // given f is rank one: the along-line derivative is fixed by f).
  const auto J = normals_disc_line(40);
  DirectionBins bins;
  bins.n_angle = 36;
  ContactOptions opt;
  opt.threads = 2;
  opt.points_per_shift = 4096;
  opt.tv_tolerance = 0.0;
  const FirstContactNormals arcs = conditional_first_contact_normals(J, bins, opt, NormalIntegration::Arcs);
  opt.points_per_shift = 64;
  opt.tv_tolerance = 1e-3;
  const FirstContactNormals gn = conditional_first_contact_normals(J, bins, opt, NormalIntegration::GradientNoise);
  for (Eigen::Index b = 0; b < bins.size(); ++b) {
    INFO("bin " << b << " arcs " << arcs.normals.probability(b) << " +- " << arcs.normal_std_error(b)
                << " gradient noise " << gn.normals.probability(b) << " +- " << gn.normal_std_error(b));
    CHECK(std::abs(arcs.normals.probability(b) - gn.normals.probability(b)) <=
          4.5 * std::hypot(arcs.normal_std_error(b), gn.normal_std_error(b)) + 1e-9);
  }
  // The doubling stopped at the tolerance, past the first round.
  CHECK(gn.tolerance_met);
  CHECK(gn.estimated_tv <= 1e-3);
  CHECK(gn.contact.points_per_shift > 64);
  CHECK(gn.contact.points_per_shift <= opt.max_points_per_shift);
  // The bin means are inside their bins: mass x unit vectors within half a bin of each other.
  const double half_bin = 3.14159265358979323846 / bins.n_angle;
  for (Eigen::Index b = 0; b < bins.size(); ++b) {
    const double p = gn.normals.probability(b);
    if (!(p > 1e-12)) continue;
    const Eigen::Vector2d m = gn.normals.bin_mean.col(b);
    CHECK(m.norm() <= p * (1.0 + 1e-12));
    CHECK(m.norm() >= p * std::cos(half_bin));
    CHECK(bins.bin_of(m) == b);
  }
  // No exact zeros: on a nearly certain disc (concentrated normals, 72 bins) the bins on the far
  // side of the circle, which no evaluation reached, share a third of the 5.8 / n bound on the
  // mass of an unreached region, each with its share as error.
  {
    ContactOptions few = opt;
    few.tv_tolerance = 0.0;
    const FirstContactNormals c = conditional_first_contact_normals(normals_disc_line(40, 0.0, 2e-3), DirectionBins{}, few);
    CHECK(c.filled_bins > 0);
    const double evaluations = 2.0 * static_cast<double>(c.contact.points_per_shift) * few.shifts;
    CHECK(c.filled_mass == Approx(5.8 / evaluations / 3.0).epsilon(1e-12));
    CHECK((c.normals.probability.array() > 0.0).all());
    CHECK((c.normal_std_error.array() > 0.0).all());
    CHECK(c.normals.probability.sum() == Approx(1.0).epsilon(1e-12));
  }
  // tv_tolerance = 0: one round; and a budget cap is honoured.
  opt.tv_tolerance = 0.0;
  CHECK(conditional_first_contact_normals(J, bins, opt).contact.points_per_shift == 64);
  opt.tv_tolerance = 1e-9;
  opt.max_points_per_shift = 256;
  const FirstContactNormals capped = conditional_first_contact_normals(J, bins, opt);
  CHECK(capped.contact.points_per_shift == 256);
  CHECK_FALSE(capped.tolerance_met);
}

TEST_CASE("the normals pass rejects bad input", "[normals]") {
  const auto J = normals_disc_line(10);
  DirectionBins bins3;
  bins3.dim = 3;
  CHECK_THROWS_AS(conditional_first_contact_normals(J, bins3), gpis::Error);  // 3-D bins, a 2-D joint
  ContactOptions few;
  few.shifts = 1;
  CHECK_THROWS_AS(conditional_first_contact_normals(J, DirectionBins{}, few), gpis::Error);
  gpis::gp::JointPrediction values = J;
  values.with_gradient = false;
  CHECK_THROWS_AS(conditional_first_contact_normals(values, DirectionBins{}), gpis::Error);
  gpis::gp::JointPrediction bad = J;
  bad.mean(3) = std::nan("");
  CHECK_THROWS_AS(conditional_first_contact_normals(bad, DirectionBins{}), gpis::Error);
  // A line that never reaches the object (shifted far off): no contact, a clear error.
  const auto miss = normals_disc_line(10, 5.0, 1e-4);
  CHECK_THROWS_AS(conditional_first_contact_normals(miss, DirectionBins{}), gpis::Error);
  // Or, when asked, the result says so (reached false, every bin 0) for the caller to decide.
  const FirstContactNormals none =
      conditional_first_contact_normals(miss, DirectionBins{}, {}, NormalIntegration::Automatic, NoContact::Report);
  CHECK_FALSE(none.reached);
  CHECK_FALSE(none.tolerance_met);
  CHECK(none.normals.probability.size() == DirectionBins{}.size());
  CHECK(none.normals.probability.cwiseAbs().maxCoeff() == 0.0);
  CHECK(conditional_first_contact_normals(normals_disc_line(10), DirectionBins{}, {}, NormalIntegration::Automatic,
                                          NoContact::Report)
            .reached);
}
