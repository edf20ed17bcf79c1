// Contact distributions along a line (paper Sec. V.A): the exact discrete
// first-contact distribution (3b) against brute-force Monte Carlo, and the
// paper's formula (3a) against a direct evaluation.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "grasp/grasp_fixtures.h"
#include "gpis/grasp/contact_distribution.h"
#include "grasp/synthetic_joint.h"

using namespace gpis::grasp;

using grasp_fixtures::kPi;

namespace {

// Disc of radius 0.4 at (1, 0.1); the line runs from (0, 0) along +x over [0, 2].
gpis::gp::JointPrediction disc_line(Eigen::Index T, double s2 = 0.04, double ell = 0.3) {
  return synthetic::se_joint(
      synthetic::line_points(Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(1.0, 0.0), 2.0, T), s2,
      ell, Eigen::Vector2d(1.0, 0.1), 0.4);
}

// The f block of a line's joint, and ContactOptions for `method` (the rest default).
struct LineValues {
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
};
LineValues values_of(const gpis::gp::JointPrediction& J) {
  LineValues v;
  split_values(J, v.m, v.S);
  return v;
}
ContactOptions options_for(ContactMethod method) {
  ContactOptions o;
  o.method = method;
  return o;
}

// Empirical first-index-with-f<=0 histogram (last entry: miss) from samples.
Eigen::VectorXd empirical_first(const Eigen::MatrixXd& F) {
  const Eigen::Index T = F.rows();
  Eigen::VectorXd h = Eigen::VectorXd::Zero(T + 1);
  for (Eigen::Index j = 0; j < F.cols(); ++j) {
    Eigen::Index k = 0;
    while (k < T && F(k, j) > 0.0) ++k;
    h(k) += 1.0;
  }
  return h / static_cast<double>(F.cols());
}
}  // namespace

TEST_CASE("exact first-contact distribution matches brute-force Monte Carlo", "[contact]") {
  const auto method = GENERATE(ContactMethod::LineOrder, ContactMethod::Conditional);
  const bool conditional = method == ContactMethod::Conditional;
  INFO((conditional ? "conditional" : "line order"));
  for (Eigen::Index T : {8, 40}) {
    const auto J = disc_line(T);
    const auto [m, S] = values_of(J);
    ContactOptions opt = options_for(method);
    opt.points_per_shift = 8192;
    const ContactDistribution d = first_contact_distribution(J, opt);
    REQUIRE(d.probability.size() == T);
    CHECK(d.probability.allFinite());
    CHECK(d.probability.sum() + d.p_miss == Approx(1.0).epsilon(1e-12));
    CHECK((d.probability.array() >= 0.0).all());
    const Eigen::Index N = 400000;
    const Eigen::VectorXd h = empirical_first(synthetic::sample(m, S, N, 7 + T));
    // Tolerance: 4.5 binomial standard errors of the MC estimate (with ~80
    // comparisons a 4.5-sigma excursion has probability < 6e-4) plus 4.5 QMC
    // standard errors of the analytic estimate, plus 1e-6 for empty bins.
    // Per index only where the analytic estimate is resolved (p >= 1e-4): in the
    // far tail the line-order estimator can see no sample path at all and then
    // reports 0 +- 0 (documented limitation); the cumulative check below covers
    // the tail mass.
    double cdf = 0.0, cdf_mc = 0.0, cdf_var_qmc = 0.0;
    for (Eigen::Index k = 0; k <= T; ++k) {
      const double p = k < T ? d.probability(k) : d.p_miss;
      const double se_qmc = k < T ? d.std_error(k) : d.p_miss_std_error;
      const double se_mc = std::sqrt(std::max(p * (1.0 - p), 1e-12) / static_cast<double>(N));
      INFO("T = " << T << " k = " << k << " analytic " << p << " +- " << se_qmc << " MC " << h(k));
      if (p >= 1e-4) CHECK(std::abs(p - h(k)) <= 4.5 * (se_mc + se_qmc) + 1e-6);
      // The conditional estimator's integrand is smooth: a bin that sampling reaches
      // (here: at least 20 of 4e5 paths) never comes out exactly 0.
      if (conditional && h(k) * static_cast<double>(N) >= 20) CHECK(p > 0.0);
      cdf += p;
      cdf_mc += h(k);
      cdf_var_qmc += se_qmc * se_qmc;  // (upper bound up to correlations; indicative)
      const double se_cdf = std::sqrt(std::max(cdf * (1.0 - cdf), 1e-12) / static_cast<double>(N));
      CHECK(std::abs(cdf - cdf_mc) <= 4.5 * (se_cdf + std::sqrt(cdf_var_qmc)) + 1e-6);
    }
  }
}

TEST_CASE("highly correlated fine lines stay consistent with sampling", "[contact][heavy]") {
  // T = 200 on a length-2 line with l = 0.5: adjacent correlation ~ 0.9998.
  const auto J = disc_line(200, 0.02, 0.5);
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(J, m, S);
  const auto method = GENERATE(ContactMethod::LineOrder, ContactMethod::Conditional);
  ContactOptions opt;
  opt.method = method;
  opt.points_per_shift = 4096;
  const ContactDistribution d = first_contact_distribution(J, opt);
  if (method == ContactMethod::LineOrder) CHECK(d.jitter_added == Approx(1e-10 * 0.02));  // reported controlled jitter
  else CHECK(d.covariance_error <= 1e-12 * 0.02);  // the factor's dropped residual, reported
  CHECK(d.probability.allFinite());
  CHECK(d.probability.sum() + d.p_miss == Approx(1.0).epsilon(1e-12));
  const Eigen::Index N = 200000;
  const Eigen::VectorXd h = empirical_first(synthetic::sample(m, S, N, 99));
  // Compare on coarse windows of 10 points (sum of probabilities), same
  // tolerance rule and the same p >= 1e-4 resolution limit as above.
  double cdf = 0.0, cdf_mc = 0.0;
  for (Eigen::Index w = 0; w < 20; ++w) {
    const double p = d.probability.segment(10 * w, 10).sum();
    const double se = std::sqrt(d.std_error.segment(10 * w, 10).squaredNorm());
    const double q = h.segment(10 * w, 10).sum();
    const double se_mc = std::sqrt(std::max(p * (1.0 - p), 1e-12) / static_cast<double>(N));
    INFO("window " << w << " analytic " << p << " MC " << q);
    if (p >= 1e-4) CHECK(std::abs(p - q) <= 4.5 * (se_mc + se) + 1e-6);
    cdf += p;
    cdf_mc += q;
    const double se_cdf = std::sqrt(std::max(cdf * (1.0 - cdf), 1e-12) / static_cast<double>(N));
    CHECK(std::abs(cdf - cdf_mc) <= 4.5 * (se_cdf + std::sqrt(d.std_error.head(10 * w + 10).squaredNorm())) + 1e-6);
  }
}

TEST_CASE("degenerate lines: zero variance, start inside, certain miss", "[contact]") {
  const Eigen::Index T = 6;
  Eigen::VectorXd m(T);
  m << 0.5, 0.3, 0.1, -0.1, -0.3, 0.2;
  const Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(T, T);
  const ContactDistribution d = first_contact_distribution(m, zero);
  CHECK(d.degenerate);
  CHECK(d.probability(3) == 1.0);
  CHECK(d.probability.sum() == 1.0);
  CHECK(d.p_miss == 0.0);
  const PaperContactDistribution pd = paper_contact_distribution(m, zero);
  CHECK(pd.degenerate);
  CHECK(pd.probability(3) == 1.0);

  const Eigen::VectorXd outside = Eigen::VectorXd::Constant(T, 1.0);
  const ContactDistribution miss = first_contact_distribution(outside, zero);
  CHECK(miss.p_miss == 1.0);
  CHECK(miss.conditional_on_contact().isZero());

  // Start inside: f_0 ~ N(-1, 0.01): P(first = 0) = Phi(10) ~ 1, flagged.
  Eigen::MatrixXd S = 0.01 * Eigen::MatrixXd::Identity(T, T);
  const ContactDistribution inside = first_contact_distribution(-outside, S);
  CHECK(inside.starts_inside_likely);
  CHECK(inside.probability(0) == Approx(normal_cdf(10.0)).epsilon(1e-12));
  CHECK(inside.probability.allFinite());

  CHECK_THROWS_AS(first_contact_distribution(m, Eigen::MatrixXd::Zero(3, 3)), gpis::Error);
}

TEST_CASE("independent points give the product formula exactly", "[contact]") {
  // Independent f_k: P(first = k) = prod_{j<k} q_j (1 - q_k), q_j = Phi(m_j / s_j). The
  // line-order pass is exact here (every conditional is its marginal); the default
  // (conditional, adaptive) is within its standard errors.
  const Eigen::Index T = 12;
  Eigen::VectorXd m = Eigen::VectorXd::LinSpaced(T, 1.0, -1.0);
  Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(T, 0.3, 0.8);
  const Eigen::MatrixXd S = s.array().square().matrix().asDiagonal();
  ContactOptions line_order;
  line_order.method = ContactMethod::LineOrder;
  line_order.tv_tolerance = 0.0;
  const ContactDistribution d = first_contact_distribution(m, S, line_order);
  const ContactDistribution dflt = first_contact_distribution(m, S);
  CHECK(dflt.tolerance_met);
  double prefix = 1.0;
  for (Eigen::Index k = 0; k < T; ++k) {
    const double q = normal_cdf(m(k) / s(k));
    CHECK(d.probability(k) == Approx(prefix * (1.0 - q)).margin(1e-14));
    CHECK(std::abs(dflt.probability(k) - prefix * (1.0 - q)) <= 4.0 * dflt.std_error(k) + 1e-15);
    prefix *= q;
  }
  CHECK(d.p_miss == Approx(prefix).margin(1e-14));
  CHECK(std::abs(dflt.p_miss - prefix) <= 4.0 * dflt.p_miss_std_error + 1e-15);
}

TEST_CASE("paper formula 3a matches a direct evaluation for T = 3", "[contact]") {
  const auto J = disc_line(3, 0.09, 0.8);
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(J, m, S);
  MvnOptions mvn;
  mvn.abs_tolerance = 1e-7;
  const PaperContactDistribution pd = paper_contact_distribution(J, mvn);
  // Direct: w_k = phi(m_k/s_k)/s_k * P(f_<k > 0 | f_k = 0); for k = 2 the
  // bivariate conditional orthant probability is integrated by Simpson's rule
  // over x = f_0 (1-D integral of density * conditional probability of f_1 > 0).
  Eigen::Vector3d w;
  for (int k = 0; k < 3; ++k) {
    const double dens = std::exp(-0.5 * m(k) * m(k) / S(k, k)) / std::sqrt(2.0 * kPi * S(k, k));
    double prefix = 1.0;
    if (k == 1) {
      const double cm = m(0) - S(0, 1) / S(1, 1) * m(1);
      const double cv = S(0, 0) - S(0, 1) * S(0, 1) / S(1, 1);
      prefix = 0.5 * std::erfc(-cm / std::sqrt(2.0 * cv));
    }
    if (k == 2) {
      Eigen::Vector2d c(S(0, 2), S(1, 2));
      const Eigen::Vector2d cm = m.head(2) - c * m(2) / S(2, 2);
      const Eigen::Matrix2d cc = S.topLeftCorner(2, 2) - c * c.transpose() / S(2, 2);
      const double s0 = std::sqrt(cc(0, 0));
      const double hi = cm(0) + 10.0 * s0;
      const int n = 20000;  // Simpson, even n
      double acc = 0.0;
      for (int i = 0; i <= n; ++i) {
        const double x = hi * i / n;
        const double px = std::exp(-0.5 * std::pow((x - cm(0)) / s0, 2)) / (s0 * std::sqrt(2 * kPi));
        const double mu1 = cm(1) + cc(0, 1) / cc(0, 0) * (x - cm(0));
        const double v1 = cc(1, 1) - cc(0, 1) * cc(0, 1) / cc(0, 0);
        const double q = 0.5 * std::erfc(-mu1 / std::sqrt(2.0 * v1));
        acc += (i == 0 || i == n ? 1.0 : (i % 2 ? 4.0 : 2.0)) * px * q;
      }
      prefix = acc * hi / n / 3.0;
    }
    w(k) = dens * prefix;
    CHECK(pd.density_at_zero(k) == Approx(dens).epsilon(1e-12));
    CHECK(std::abs(pd.prefix_given_zero(k) - prefix) <= pd.prefix_error(k) + 1e-9);
  }
  CHECK(pd.normaliser == Approx(w.sum()).epsilon(1e-5));
  for (int k = 0; k < 3; ++k) CHECK(pd.probability(k) == Approx(w(k) / w.sum()).margin(1e-5));
  CHECK(pd.probability.sum() == Approx(1.0));
  CHECK(pd.probability_with_miss.sum() == Approx(1.0 - pd.p_miss));
}

TEST_CASE("the paper formula's CDFs share one work budget", "[contact]") {
  // T = 120 points: 119 CDFs of dimension up to 119. A tolerance of 1e-6 would run for
  // minutes per CDF; the shared budget bounds the call and all_converged says it stopped.
  const auto J = disc_line(120);
  MvnOptions mvn;
  mvn.abs_tolerance = 1e-6;
  mvn.shifts = 8;
  mvn.initial_points = 32;
  mvn.max_work = 2e8;
  const PaperContactDistribution pd = paper_contact_distribution(J, mvn);
  CHECK_FALSE(pd.all_converged);
  // Beyond the budget only the first rounds (32 x 8 points per CDF) can be spent.
  double first_rounds = 0.0;
  for (int k = 1; k < 120; ++k) first_rounds += 256.0 * 0.5 * k * (k + 1);
  CHECK(pd.work <= mvn.max_work + first_rounds);
  CHECK(pd.work > 0.0);
  CHECK(pd.probability.sum() == Approx(1.0));
  CHECK((pd.probability.array() >= 0.0).all());
}

TEST_CASE("no bin is an exact 0 where sampling finds mass, even on a small budget", "[contact]") {
  // Far-tail bins: past the disc's near side (certain contact) the line-order pass on 8 x 32
  // points reaches few paths; 4e5 samples still see mass there.
  const auto method = GENERATE(ContactMethod::LineOrder, ContactMethod::Conditional);
  INFO((method == ContactMethod::Conditional ? "conditional" : "line order"));
  const Eigen::Index T = 40;
  const auto J = disc_line(T, 0.09, 0.3);
  const auto [m, S] = values_of(J);
  ContactOptions opt = options_for(method);
  opt.points_per_shift = 32;
  opt.tv_tolerance = 0.0;
  const ContactDistribution d = first_contact_distribution(J, opt);
  const Eigen::Index N = 400000;
  const Eigen::VectorXd h = empirical_first(synthetic::sample(m, S, N, 11));
  int sampled = 0;
  for (Eigen::Index k = 0; k <= T; ++k) {
    const double p = k < T ? d.probability(k) : d.p_miss;
    INFO("k = " << k << " estimate " << p << " sampled " << h(k));
    if (h(k) > 0.0) {
      ++sampled;
      CHECK(p > 0.0);
    }
  }
  CHECK(sampled > 10);
  // The line-order pass did leave bins unreached here: the check above saw their fill.
  if (method == ContactMethod::LineOrder) CHECK(d.unreached_bins > 0);
  CHECK(d.probability.sum() + d.p_miss == Approx(1.0).epsilon(1e-12));
  // A filled bin reports 1e-3 of its bound u with standard error u/2 (so p <= 2e-3 se), and the
  // prefixes still telescope.
  int flagged = 0;
  for (Eigen::Index k = 0; k <= T; ++k)
    if (d.unreached[static_cast<std::size_t>(k)]) {
      ++flagged;
      const double p = k < T ? d.probability(k) : d.p_miss, se = k < T ? d.std_error(k) : d.p_miss_std_error;
      CHECK(se > 0.0);
      CHECK(p > 0.0);
      CHECK(p <= 2e-3 * se * (1.0 + 1e-12));
    }
  CHECK(flagged == d.unreached_bins);
  CHECK(d.unreached_mass <= 1e-3 * d.unreached_bins);
  double mass = 1.0;
  for (Eigen::Index k = 0; k < T; ++k) CHECK(d.prefix(k) == Approx(mass -= d.probability(k)).margin(1e-15));
  // A bin that provably has no mass stays exactly 0: zero variance, contact at k = 3.
  Eigen::VectorXd m0(6);
  m0 << 0.5, 0.3, 0.1, -0.1, -0.3, 0.2;
  const ContactDistribution z = first_contact_distribution(m0, Eigen::MatrixXd::Zero(6, 6), opt);
  CHECK(z.unreached_bins == 0);
  CHECK(z.probability(3) == 1.0);
  CHECK(z.probability.sum() == 1.0);
}

TEST_CASE("the default's standard errors cover its error on a closed form", "[contact]") {
  // Independent points (the product formula is exact), 100 seeds x 13 bins (with the miss bin).
  // With 16 shifts the plain ratio (p - exact) / se is Student-t-like with 15 degrees of
  // freedom (E z^2 = 15/13); the reported std_error is widened by t_15(0.99865) / 3 = 1.195,
  // so that |z| <= 3 should hold on 99.73 % of bins (E z^2 = 0.81).
  const Eigen::Index T = 12;
  Eigen::VectorXd m = Eigen::VectorXd::LinSpaced(T, 1.0, -1.0);
  Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(T, 0.3, 0.8);
  const Eigen::MatrixXd S = s.array().square().matrix().asDiagonal();
  Eigen::VectorXd exact(T + 1);
  double prefix = 1.0;
  for (Eigen::Index k = 0; k < T; ++k) {
    const double q = normal_cdf(m(k) / s(k));
    exact(k) = prefix * (1.0 - q);
    prefix *= q;
  }
  exact(T) = prefix;
  int within = 0, n = 0;
  double z2 = 0.0;
  for (std::uint64_t seed = 1; seed <= 100; ++seed) {
    ContactOptions o;
    o.seed = seed;
    const ContactDistribution d = first_contact_distribution(m, S, o);
    CHECK(d.tolerance_met);
    for (Eigen::Index k = 0; k <= T; ++k) {
      const double p = k < T ? d.probability(k) : d.p_miss, se = k < T ? d.std_error(k) : d.p_miss_std_error;
      REQUIRE(se > 0.0);
      const double z = (p - exact(k)) / se;
      within += std::abs(z) <= 3.0;
      z2 += z * z;
      ++n;
    }
  }
  INFO("within 3 se: " << within << " of " << n << ", mean z^2 " << z2 / n);
  CHECK(static_cast<double>(within) / n >= 0.99);
  CHECK(z2 / n <= 1.5);
  CHECK(z2 / n >= 0.5);
}

TEST_CASE("the control variates agree with the plain conditional estimator and shrink its error", "[contact]") {
  // Two lines: through the disc (one crossing where it enters, h_k = d_k there) and past its edge
  // (P(miss) in between, crossings in and out). Same lattice points (same seed and budget).
  for (double offset : {0.1, 0.42}) {
    const auto J = synthetic::se_joint(
        synthetic::line_points(Eigen::Vector2d(0.0, offset), Eigen::Vector2d(1.0, 0.0), 2.0, 60), 0.04, 0.3,
        Eigen::Vector2d(1.0, 0.1), 0.4);
    ContactOptions with, without;
    with.tv_tolerance = without.tv_tolerance = 0.0;
    with.points_per_shift = without.points_per_shift = with.max_points_per_shift = without.max_points_per_shift = 2048;
    without.control_variates = false;
    const ContactDistribution a = first_contact_distribution(J, with), b = first_contact_distribution(J, without);
    INFO("offset " << offset << ", control bins " << a.control_bins << ", P(miss) " << b.p_miss);
    CHECK(a.control_bins > 0);
    CHECK(b.control_bins == 0);
    CHECK(a.probability.sum() + a.p_miss == Approx(1.0).epsilon(1e-12));
    for (Eigen::Index k = 0; k <= a.probability.size(); ++k) {
      const bool miss = k == a.probability.size();
      const double pa = miss ? a.p_miss : a.probability(k), pb = miss ? b.p_miss : b.probability(k);
      const double sa = miss ? a.p_miss_std_error : a.std_error(k), sb = miss ? b.p_miss_std_error : b.std_error(k);
      INFO("k " << k << ": " << pa << " +- " << sa << " vs " << pb << " +- " << sb);
      CHECK(std::abs(pa - pb) <= 4.5 * std::hypot(sa, sb) + 1e-9);
    }
    // The error itself (not the reported standard error, which has floors): the spread of the
    // estimates over 12 seeds at 512 points, summed over the bins, falls to under a half.
    const Eigen::Index T = a.probability.size();
    Eigen::MatrixXd runs_with(T + 1, 12), runs_without(T + 1, 12);
    for (int seed = 0; seed < 12; ++seed) {
      ContactOptions o1 = with, o2 = without;
      o1.seed = o2.seed = 100 + static_cast<std::uint64_t>(seed);
      o1.points_per_shift = o2.points_per_shift = o1.max_points_per_shift = o2.max_points_per_shift = 512;
      const ContactDistribution x = first_contact_distribution(J, o1), y = first_contact_distribution(J, o2);
      runs_with.col(seed) << x.probability, x.p_miss;
      runs_without.col(seed) << y.probability, y.p_miss;
    }
    auto spread = [](const Eigen::MatrixXd& r) {
      const Eigen::MatrixXd c = r.colwise() - r.rowwise().mean();
      return (c.rowwise().squaredNorm() / static_cast<double>(r.cols() - 1)).cwiseSqrt().sum();
    };
    INFO("summed spread with controls " << spread(runs_with) << ", without " << spread(runs_without));
    CHECK(spread(runs_with) < 0.5 * spread(runs_without));
  }
}
