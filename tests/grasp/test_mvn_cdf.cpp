// Tests of the Genz-Bretz MVN box probability against closed forms.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include "gpis/error.h"
#include "grasp/grasp_fixtures.h"
#include "gpis/grasp/mvn_cdf.h"

using gpis::grasp::MvnOptions;
using gpis::grasp::mvn_orthant_positive;
using gpis::grasp::mvn_probability;
using gpis::grasp::normal_cdf;
using gpis::grasp::normal_quantile;
using gpis::grasp::normal_quantile_approx;
using gpis::grasp::NormalTailTable;

namespace {
const double kInf = std::numeric_limits<double>::infinity();
}  // namespace
using grasp_fixtures::kPi;
using grasp_fixtures::vec;

TEST_CASE("normal quantile inverts the normal cdf in both tails", "[mvn]") {
  for (double p : {1e-300, 1e-20, 1e-8, 0.001, 0.02425, 0.1, 0.3, 0.5, 0.7, 0.97575, 0.999}) {
    const double x = normal_quantile(p);
    CHECK(normal_cdf(x) == Approx(p).epsilon(1e-12));
  }
  // Upper tail: Phi(-x) for the quantile of 1 - q (q representable in 1 - q).
  CHECK(normal_quantile(0.5) == Approx(0.0).margin(1e-15));
  CHECK(normal_quantile(0.975) == Approx(1.959963984540054).epsilon(1e-13));
  CHECK(std::isinf(normal_quantile(0.0)));
  CHECK_THROWS_AS(normal_quantile(1.5), gpis::Error);
}

TEST_CASE("normal quantile is at full precision: a Halley step on erfc does not move it", "[mvn]") {
  // An independent route: one Halley step on Phi(x) - p (tail-safe form) from the returned x;
  // the step is the quantile's own error to second order.
  double worst = 0.0;
  std::vector<double> ps;
  for (double p = 1e-300; p < 0.5; p *= p < 1e-3 ? 3.7 : 1.013) ps.push_back(p);
  for (double q = 0.5; q > 1e-12; q /= 1.013) ps.push_back(1.0 - q);  // the upper half
  for (const double p : ps) {
    const double x = normal_quantile(p);
    const double e = x > 0.0 ? (1.0 - p) - normal_cdf(-x) : normal_cdf(x) - p;
    const double u = e * std::sqrt(2.0 * kPi) * std::exp(0.5 * x * x);
    const double step = u / (1.0 + 0.5 * x * u);
    // 1 - p is exact for p >= 0.5, so the upper half is judged on the same terms.
    worst = std::max(worst, std::abs(step) / std::max(std::abs(x), 1e-3));
  }
  CHECK(worst <= 4e-15);
  CHECK(normal_quantile(0.5) == 0.0);
  CHECK(normal_quantile(1e-300) == Approx(-37.0470962993612).epsilon(1e-13));  // scipy ndtri
}

TEST_CASE("bivariate orthant probability matches 1/4 + asin(rho)/(2 pi)", "[mvn]") {
  MvnOptions opt;
  opt.abs_tolerance = 1e-6;
  for (double rho : {-0.95, -0.5, 0.0, 0.3, 0.8, 0.999}) {
    Eigen::Matrix2d S;
    S << 1.0, rho, rho, 1.0;
    const auto r = mvn_orthant_positive(Eigen::Vector2d::Zero(), S, opt);
    const double truth = 0.25 + std::asin(rho) / (2.0 * kPi);
    INFO("rho = " << rho << " p = " << r.probability << " err = " << r.error);
    CHECK(std::abs(r.probability - truth) <= std::max(r.error, 1e-12) + 1e-12);
    CHECK(r.error <= 1e-6);
  }
}

TEST_CASE("independent variables give the product of univariate masses", "[mvn]") {
  const int n = 6;
  const Eigen::VectorXd mu = vec({0.3, -1.0, 2.0, 0.0, 0.5, -0.2});
  const Eigen::VectorXd sd = vec({1.0, 0.5, 2.0, 1.5, 0.1, 3.0});
  const Eigen::VectorXd lo = vec({-1.0, -kInf, 0.0, -0.5, 0.45, 1.0});
  const Eigen::VectorXd hi = vec({1.0, -0.5, kInf, 2.0, 0.6, kInf});
  double truth = 1.0;
  for (int i = 0; i < n; ++i)
    truth *= normal_cdf((hi(i) - mu(i)) / sd(i)) - normal_cdf((lo(i) - mu(i)) / sd(i));
  const Eigen::MatrixXd S = sd.array().square().matrix().asDiagonal();
  const auto r = mvn_probability(mu, S, lo, hi);
  // Independent: the separated integrand is constant, so the estimate is exact.
  CHECK(r.probability == Approx(truth).epsilon(1e-12));
  CHECK(r.rank == n);
}

TEST_CASE("trivariate orthant probability matches the closed form", "[mvn]") {
  // P(X > 0) = 1/8 + (asin r12 + asin r13 + asin r23) / (4 pi)  (zero mean).
  Eigen::Matrix3d R;
  R << 1.0, 0.6, -0.3, 0.6, 1.0, 0.2, -0.3, 0.2, 1.0;
  const double truth = 0.125 + (std::asin(0.6) + std::asin(-0.3) + std::asin(0.2)) / (4.0 * kPi);
  // Scaling variables does not change an orthant probability.
  const Eigen::Vector3d s(2.0, 0.5, 3.0);
  const Eigen::Matrix3d S = s.asDiagonal() * R * s.asDiagonal();
  MvnOptions opt;
  opt.abs_tolerance = 1e-5;
  const auto r = mvn_orthant_positive(Eigen::Vector3d::Zero(), S, opt);
  CHECK(std::abs(r.probability - truth) <= r.error);
  CHECK(r.status == gpis::grasp::MvnStatus::Converged);

  SECTION("the 3-sigma error estimate covers the truth for most seeds") {
    // 12 shifts: the t-statistic with 11 dof exceeds 3 with probability ~1.2%,
    // so among 40 seeds at most a couple of misses are expected; allow 3.
    MvnOptions quick;
    quick.initial_points = 16;
    quick.abs_tolerance = 1.0;  // one round only: a coarse estimate with an honest error
    int misses = 0;
    for (std::uint64_t seed = 1; seed <= 40; ++seed) {
      quick.seed = seed;
      const auto q = mvn_orthant_positive(Eigen::Vector3d::Zero(), S, quick);
      if (std::abs(q.probability - truth) > q.error) ++misses;
    }
    CHECK(misses <= 3);
  }
}

TEST_CASE("equicorrelated rho = 1/2 orthant probability is 1/(n+1)", "[mvn]") {
  const int n = 10;
  const Eigen::MatrixXd S =
      0.5 * Eigen::MatrixXd::Identity(n, n) + 0.5 * Eigen::MatrixXd::Ones(n, n);
  MvnOptions opt;
  opt.abs_tolerance = 2e-4;
  const auto r = mvn_orthant_positive(Eigen::VectorXd::Zero(n), S, opt);
  CHECK(std::abs(r.probability - 1.0 / (n + 1)) <= r.error);
  CHECK(r.error <= 2e-4);
  // Reordering must not change the answer (same seed, both orders).
  opt.reorder = false;
  const auto r2 = mvn_orthant_positive(Eigen::VectorXd::Zero(n), S, opt);
  CHECK(std::abs(r2.probability - 1.0 / (n + 1)) <= r2.error);
}

TEST_CASE("rank-deficient covariance is handled and reported", "[mvn]") {
  Eigen::Matrix2d same;
  same << 1.0, 1.0, 1.0, 1.0;  // X2 = X1
  auto r = mvn_orthant_positive(Eigen::Vector2d(0.5, 0.5), same);
  CHECK(r.rank == 1);
  CHECK(r.rank_deficient);
  CHECK(r.probability == Approx(normal_cdf(0.5)).epsilon(1e-12));
  Eigen::Matrix2d opposite;
  opposite << 1.0, -1.0, -1.0, 1.0;  // X2 = -X1: both > 0 impossible
  r = mvn_orthant_positive(Eigen::Vector2d::Zero(), opposite);
  CHECK(r.probability == Approx(0.0).margin(1e-15));
  // Three variables, the third the sum of the first two: P(X1>0, X2>0, X1+X2>0) = 1/4.
  Eigen::Matrix3d sum;
  sum << 1, 0, 1, 0, 1, 1, 1, 1, 2;
  r = mvn_orthant_positive(Eigen::Vector3d::Zero(), sum);
  CHECK(r.rank == 2);
  CHECK(std::abs(r.probability - 0.25) <= r.error + 1e-12);
  // Zero covariance: deterministic.
  r = mvn_orthant_positive(Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Matrix3d::Zero());
  CHECK(r.probability == 1.0);
  CHECK(r.status == gpis::grasp::MvnStatus::Exact);
}

TEST_CASE("mvn_probability rejects bad input", "[mvn]") {
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  CHECK_THROWS_AS(mvn_orthant_positive(Eigen::Vector3d::Zero(), I), gpis::Error);
  Eigen::Matrix2d asym;
  asym << 1, 0.5, 0.1, 1;
  CHECK_THROWS_AS(mvn_orthant_positive(Eigen::Vector2d::Zero(), asym), gpis::Error);
  CHECK_THROWS_AS(mvn_probability(Eigen::Vector2d::Zero(), I, Eigen::Vector2d(1, 0),
                                  Eigen::Vector2d(0, 1)),
                  gpis::Error);
  Eigen::Matrix2d indefinite;
  indefinite << 1, 2, 2, 1;
  CHECK_THROWS_AS(mvn_orthant_positive(Eigen::Vector2d::Zero(), indefinite), gpis::Error);
}

TEST_CASE("the tabulated normal tail and the unrefined quantile meet their stated accuracy", "[mvn]") {
  const NormalTailTable& table = NormalTailTable::instance();
  double worst = 0.0;
  for (double x = -10.0; x <= 10.0; x += 1.0 / 4096.0 + 1e-7)  // off the nodes
    worst = std::max(worst, std::abs(table.upper(x) - normal_cdf(-x)));
  CHECK(worst <= 1e-11);
  CHECK(table.upper(-1e300) == 1.0);
  CHECK(table.upper(1e300) == 0.0);
  CHECK(std::isnan(table.upper(std::nan(""))));
  double rel = 0.0;
  for (double p = 1e-15; p < 1.0; p = p < 0.5 ? p * 1.37 : 1.0 - (1.0 - p) / 1.37) {
    if (p > 1.0 - 1e-15) break;
    const double x = normal_quantile(p);
    if (std::abs(x) > 1e-3) rel = std::max(rel, std::abs(normal_quantile_approx(p) - x) / std::abs(x));
  }
  CHECK(rel <= 1.2e-9);
}

TEST_CASE("the work budget bounds a high-dimensional call and says so", "[mvn]") {
  // Equicorrelated rho = 1/2, n = 60: P = 1/61. A tolerance of 1e-9 cannot be met; the
  // work budget (evaluations * n (n + 1) / 2) stops the doubling and the status says so.
  const int n = 60;
  const Eigen::MatrixXd S = 0.5 * Eigen::MatrixXd::Identity(n, n) + 0.5 * Eigen::MatrixXd::Ones(n, n);
  MvnOptions opt;
  opt.abs_tolerance = 1e-9;
  opt.shifts = 8;
  opt.initial_points = 64;
  opt.max_work = 5e7;
  const auto r = mvn_orthant_positive(Eigen::VectorXd::Zero(n), S, opt);
  CHECK(r.status == gpis::grasp::MvnStatus::MaxEvaluations);
  CHECK(r.work == Approx(static_cast<double>(r.evaluations) * n * (n + 1) / 2.0));
  CHECK(r.work <= opt.max_work);
  CHECK(r.evaluations < opt.max_evaluations);
  // Still an estimate with an honest error.
  CHECK(std::abs(r.probability - 1.0 / (n + 1)) <= r.error + 1e-12);
  // A larger budget goes further (more evaluations, a smaller error).
  opt.max_work = 4e8;
  const auto r2 = mvn_orthant_positive(Eigen::VectorXd::Zero(n), S, opt);
  CHECK(r2.evaluations > r.evaluations);
  CHECK(r2.work <= opt.max_work);
  opt.max_work = 0.0;
  CHECK_THROWS_AS(mvn_orthant_positive(Eigen::VectorXd::Zero(n), S, opt), gpis::Error);
}

TEST_CASE("student t quantiles match tabulated values", "[mvn]") {
  using gpis::grasp::student_t_quantile;
  CHECK(student_t_quantile(0.975, 1) == Approx(12.706204736).epsilon(1e-9));  // exact (Cauchy)
  CHECK(student_t_quantile(0.975, 2) == Approx(4.302652730).epsilon(1e-9));   // exact
  // R: qt(p, df). The expansion is within 1e-3 relative from 5 degrees of freedom.
  CHECK(student_t_quantile(0.975, 5) == Approx(2.570581836).epsilon(1e-3));
  CHECK(student_t_quantile(0.995, 15) == Approx(2.946712883).epsilon(1e-4));
  CHECK(student_t_quantile(0.999, 30) == Approx(3.385184866).epsilon(1e-4));
  CHECK(student_t_quantile(0.5, 7) == 0.0);
  CHECK_THROWS_AS(student_t_quantile(0.975, 0), gpis::Error);
  CHECK_THROWS_AS(student_t_quantile(0.2, 3), gpis::Error);
}

namespace {
// P(X > h, Y > k) = int_h^inf phi(x) Phi((rho x - k) / sqrt(1 - rho^2)) dx by composite Simpson in
// long double (an independent route to bivariate_normal_upper, for |rho| < 1).
double bivariate_by_quadrature(double h, double k, double rho) {
  const long double s = std::sqrt(1.0L - static_cast<long double>(rho) * rho);
  const long double lo = std::max<long double>(h, -9.0L), hi = 9.0L;  // the mass beyond 9 is < 2e-19
  const long n = 200000;  // even
  const long double step = (hi - lo) / n;
  long double sum = 0.0L;
  for (long i = 0; i <= n; ++i) {
    const long double x = lo + step * i;
    const long double f = std::exp(-0.5L * x * x) / std::sqrt(2.0L * kPi) *
                          0.5L * std::erfc(-(rho * x - k) / s / std::sqrt(2.0L));
    sum += f * (i == 0 || i == n ? 1.0L : (i % 2 ? 4.0L : 2.0L));
  }
  return static_cast<double>(sum * step / 3.0L);
}
}  // namespace

TEST_CASE("the bivariate normal upper probability matches quadrature, closed forms and its identities", "[mvn]") {
  using gpis::grasp::bivariate_normal_upper;
  // Orthant: 1/4 + asin(rho) / (2 pi), on both branches and the reflected one.
  for (double rho : {-0.999999, -0.99, -0.93, -0.5, 0.0, 0.3, 0.9249, 0.9251, 0.99, 0.9999, 0.99999999})
    CHECK(std::abs(bivariate_normal_upper(0.0, 0.0, rho) - (0.25 + std::asin(rho) / (2.0 * kPi))) < 1e-14);
  // The limits rho = 0, 1, -1.
  for (double h : {-2.0, -0.3, 0.0, 0.7, 3.0})
    for (double k : {-1.5, 0.0, 0.4, 2.5}) {
      CHECK(std::abs(bivariate_normal_upper(h, k, 0.0) - normal_cdf(-h) * normal_cdf(-k)) < 1e-15);
      CHECK(std::abs(bivariate_normal_upper(h, k, 1.0) - normal_cdf(-std::max(h, k))) < 1e-15);
      CHECK(std::abs(bivariate_normal_upper(h, k, -1.0) - std::max(0.0, normal_cdf(-h) - normal_cdf(k))) < 1e-15);
    }
  // Against quadrature, on a grid that crosses both branches, near-equal and far-apart h, k and
  // the far tails (absolute error; the line pass sums these as probabilities).
  double worst = 0.0;
  for (double rho : {-0.9995, -0.95, -0.6, 0.2, 0.8, 0.92, 0.93, 0.995, 0.99995})
    for (double h : {-3.1, 0.0, 0.05, 1.3, 4.2})
      for (double k : {-2.2, -0.01, 0.9, 5.5}) {
        const double err = std::abs(bivariate_normal_upper(h, k, rho) - bivariate_by_quadrature(h, k, rho));
        worst = std::max(worst, err);
        CHECK(err < 1e-13);
      }
  INFO("worst absolute error " << worst);
  // Symmetry and the reflection identity L(h, k, rho) + L(h, -k, -rho) = Q(h) on every branch.
  for (double rho : {-0.97, -0.4, 0.5, 0.95, 0.99999})
    for (double h : {-1.0, 0.2, 2.0}) {
      const double k = 0.6 - h;
      CHECK(std::abs(bivariate_normal_upper(h, k, rho) - bivariate_normal_upper(k, h, rho)) < 1e-15);
      CHECK(std::abs(bivariate_normal_upper(h, k, rho) + bivariate_normal_upper(h, -k, -rho) - normal_cdf(-h)) < 1e-14);
    }
  // Nearly one, as a function of rho: continuous into the limit (|L(rho) - L(1)| <= sqrt(1 - rho)).
  CHECK(std::abs(bivariate_normal_upper(0.3, 0.3, 1.0 - 1e-12) - normal_cdf(-0.3)) < 1e-6);
  CHECK(bivariate_normal_upper(-40.0, 40.0, 0.999) == 0.0);
  CHECK_THROWS_AS(bivariate_normal_upper(0.0, 0.0, 1.5), gpis::Error);
  CHECK_THROWS_AS(bivariate_normal_upper(std::nan(""), 0.0, 0.5), gpis::Error);
}
