#include "gpis/grasp/mvn_cdf.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <string>

#include "gpis/error.h"

namespace gpis::grasp {

namespace {
constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;
constexpr double kSqrt2Pi = 2.50662827463100050242;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<int> first_primes(int count) {
  std::vector<int> primes;
  if (count <= 0) return primes;
  // n-th prime < n (ln n + ln ln n) for n >= 6.
  const double n = std::max(6.0, static_cast<double>(count));
  const auto limit = static_cast<std::size_t>(n * (std::log(n) + std::log(std::log(n)))) + 16;
  std::vector<bool> composite(limit + 1, false);
  for (std::size_t i = 2; i <= limit && static_cast<int>(primes.size()) < count; ++i) {
    if (composite[i]) continue;
    primes.push_back(static_cast<int>(i));
    for (std::size_t j = i * i; j <= limit; j += i) composite[j] = true;
  }
  return primes;
}

// Draw from N(0,1) truncated to (alpha, beta) by inversion at w in [0,1];
// returns the draw and sets mass = Phi(beta) - Phi(alpha). Works in the upper
// tail by reflection so that masses far out are not lost to cancellation.
inline double truncated_draw(double alpha, double beta, double w, double& mass) {
  double y;
  if (alpha > 0.0) {  // reflect: Phi(beta)-Phi(alpha) = Phi(-alpha)-Phi(-beta)
    const double qa = normal_cdf(-alpha), qb = normal_cdf(-beta);
    mass = qa - qb;
    y = -normal_quantile(qa - w * mass);
  } else {
    const double pa = normal_cdf(alpha), pb = normal_cdf(beta);
    mass = pb - pa;
    y = normal_quantile(pa + w * mass);
  }
  if (!(y >= alpha)) y = alpha;  // also catches NaN
  if (!(y <= beta)) y = beta;
  if (!std::isfinite(y)) y = std::isfinite(alpha) ? alpha : (std::isfinite(beta) ? beta : 0.0);
  return y;
}

inline double truncated_mass(double alpha, double beta) {
  if (alpha > 0.0) return normal_cdf(-alpha) - normal_cdf(-beta);
  return normal_cdf(beta) - normal_cdf(alpha);
}
}  // namespace

double normal_pdf(double x) { return kInvSqrt2Pi * std::exp(-0.5 * x * x); }

namespace {
// 20-node Gauss-Legendre rule on [-1, 1] (Newton on P_20 from Chebyshev starts).
struct GaussLegendre20 {
  double x[20], w[20];
  GaussLegendre20() {
    constexpr int n = 20;
    for (int i = 0; i < n; ++i) {
      double z = std::cos(M_PI * (i + 0.75) / (n + 0.5)), dp = 1.0;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1.0, p1 = z;
        for (int j = 2; j <= n; ++j) {
          const double p2 = ((2.0 * j - 1.0) * z * p1 - (j - 1.0) * p0) / j;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1.0);
        const double step = p1 / dp;
        z -= step;
        if (std::abs(step) < 1e-16) break;
      }
      x[i] = z;
      w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
  }
};
const GaussLegendre20& gauss_legendre_20() {
  static const GaussLegendre20 rule;
  return rule;
}
}  // namespace

double bivariate_normal_upper(double h, double k, double rho) {
  if (std::isnan(h) || std::isnan(k) || !(rho >= -1.0 && rho <= 1.0))
    throw usage_error("bivariate normal: rho must lie in [-1, 1] and h, k must not be NaN");
  const double qh = normal_cdf(-h), qk = normal_cdf(-k);
  if (rho < -0.925) return std::clamp(qh - bivariate_normal_upper(h, -k, -rho), 0.0, std::min(qh, qk));
  const GaussLegendre20& gl = gauss_legendre_20();
  const double lower = std::max(0.0, qh + qk - 1.0), upper = std::min(qh, qk);
  if (std::isinf(h) || std::isinf(k)) return h == -kInf ? qk : (k == -kInf ? qh : 0.0);
  double p;
  if (rho < 0.925) {
    // Sheppard: L = Q(h) Q(k) + (1/2pi) int_0^{asin rho} exp(-(h^2 + k^2 - 2hk sin t) / (2 cos^2 t)) dt.
    const double half = 0.5 * std::asin(rho);
    double sum = 0.0;
    for (int i = 0; i < 20; ++i) {
      const double t = half * (1.0 + gl.x[i]), st = std::sin(t), c2 = 1.0 - st * st;
      sum += gl.w[i] * std::exp(-(h * h + k * k - 2.0 * h * k * st) / (2.0 * c2));
    }
    p = qh * qk + half * sum / (2.0 * M_PI);
  } else {
    // L(rho) = Q(max(h, k)) - int_rho^1 phi2(h, k; r) dr, and with x = sqrt(1 - r^2) the integral is
    // (1/2pi) int_0^a exp(-b^2 / 2x^2 - hk / (1 + sqrt(1 - x^2))) / sqrt(1 - x^2) dx,
    // a = sqrt(1 - rho^2), b = |h - k|. Its part exp(-b^2/2x^2 - hk/2) (1 + c x^2 + e x^4), c = (4 - hk)/8,
    // e = c (12 - hk)/16 (the integrand's expansion at x = 0), integrates in closed form (by parts,
    // I_{2j} = a^{2j+1} E / (2j+1) - b^2 I_{2j-2} / (2j+1)); the rest is O(x^6) and smooth.
    const double a = std::sqrt((1.0 - rho) * (1.0 + rho)), b = std::abs(h - k), hk = h * k, c = (4.0 - hk) / 8.0,
                 e4 = c * (12.0 - hk) / 16.0;
    double closed = 0.0;
    if (a > 0.0) {
      const double e = std::exp(-0.5 * b * b / (a * a) - 0.5 * hk);  // g0 exp(-b^2 / 2a^2)
      // g0 Phi(-b/a): Phi(-b/a) <= exp(-b^2/2a^2) and b^2 >= -4hk, so it is negligible when -hk is large.
      const double tail = -hk < 1200.0 ? std::exp(-0.5 * hk) * normal_cdf(-b / a) * kSqrt2Pi : 0.0;
      const double i1 = a * e - b * tail;                                     // int_0^a
      const double i2 = (a * a * a * e - b * b * i1) / 3.0;                  // int_0^a x^2
      const double i4 = (a * a * a * a * a * e - b * b * i2) / 5.0;          // int_0^a x^4
      closed = i1 + c * i2 + e4 * i4;
      const double half = 0.5 * a;
      double sum = 0.0;
      for (int i = 0; i < 20; ++i) {
        const double x = half * (1.0 + gl.x[i]), x2 = x * x, r = std::sqrt(1.0 - x2);
        const double base = -0.5 * b * b / x2;
        sum += gl.w[i] * (std::exp(base - hk / (1.0 + r)) / r - std::exp(base - 0.5 * hk) * (1.0 + x2 * (c + e4 * x2)));
      }
      closed += half * sum;
    }
    p = normal_cdf(-std::max(h, k)) - closed / (2.0 * M_PI);
  }
  return std::clamp(p, lower, upper);
}



double normal_cdf(double x) { return 0.5 * std::erfc(-x * kInvSqrt2); }

double normal_quantile_approx(double p) {
  // Acklam's rational approximation (relative error 1.15e-9).
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                             -2.759285104469687e+02, 1.383577518672690e+02,
                             -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                             -1.556989798598866e+02, 6.680131188771972e+01,
                             -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                             -2.400758277161838e+00, -2.549732539343734e+00,
                             4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                             2.445134137142996e+00, 3.754408661907416e+00};
  constexpr double p_low = 0.02425;
  double x;
  if (p < p_low) {
    const double q = std::sqrt(-2.0 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  } else if (p <= 1.0 - p_low) {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
  } else {
    const double q = std::sqrt(-2.0 * std::log1p(-p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  return x;
}

NormalTailTable::NormalTailTable() {
  const int n = static_cast<int>(-2.0 * kLow * kInvStep) + 2;  // nodes x_0..x_{n-1}, one past the end
  value_.resize(static_cast<std::size_t>(n));
  slope_.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double x = kLow + i / kInvStep;
    value_[static_cast<std::size_t>(i)] = normal_cdf(-x);
    slope_[static_cast<std::size_t>(i)] = -normal_pdf(x) / kInvStep;
  }
}

const NormalTailTable& NormalTailTable::instance() {
  static const NormalTailTable table;
  return table;
}

double student_t_quantile(double p, int dof) {
  if (dof < 1) throw usage_error("student_t_quantile: dof must be >= 1");
  if (!(p >= 0.5 && p < 1.0)) throw usage_error("student_t_quantile: p must be in [0.5, 1)");
  if (dof == 1) return std::tan(M_PI * (p - 0.5));
  if (dof == 2) return (2.0 * p - 1.0) / std::sqrt(2.0 * p * (1.0 - p));
  const double x = normal_quantile(p), x2 = x * x, v = static_cast<double>(dof);
  const double g1 = (x2 + 1.0) * x / 4.0;
  const double g2 = ((5.0 * x2 + 16.0) * x2 + 3.0) * x / 96.0;
  const double g3 = (((3.0 * x2 + 19.0) * x2 + 17.0) * x2 - 15.0) * x / 384.0;
  const double g4 = ((((79.0 * x2 + 776.0) * x2 + 1482.0) * x2 - 1920.0) * x2 - 945.0) * x / 92160.0;
  return x + g1 / v + g2 / (v * v) + g3 / (v * v * v) + g4 / (v * v * v * v);
}

double normal_quantile(double p) {
  if (std::isnan(p) || p < 0.0 || p > 1.0)
    throw usage_error("normal_quantile: probability must lie in [0, 1]");
  if (p == 0.0) return -kInf;
  if (p == 1.0) return kInf;
  // Wichura's AS 241 (PPND16, Applied Statistics 37(3), 1988): rational approximations in
  // three ranges, relative error about 1e-16, no erfc or exp (a log in the tails).
  const double q = p - 0.5;
  if (std::abs(q) <= 0.425) {
    const double r = 0.180625 - q * q;
    return q *
           (((((((2.5090809287301226727e+03 * r + 3.3430575583588128105e+04) * r + 6.7265770927008700853e+04) * r +
                4.5921953931549871457e+04) * r + 1.3731693765509461125e+04) * r + 1.9715909503065514427e+03) * r +
             1.3314166789178437745e+02) * r + 3.3871328727963666080e+00) /
           (((((((5.2264952788528545610e+03 * r + 2.8729085735721942674e+04) * r + 3.9307895800092710610e+04) * r +
                2.1213794301586595867e+04) * r + 5.3941960214247511077e+03) * r + 6.8718700749205790830e+02) * r +
             4.2313330701600911252e+01) * r + 1.0);
  }
  double r = std::sqrt(-std::log(q < 0.0 ? p : 1.0 - p));
  double x;
  if (r <= 5.0) {
    r -= 1.6;
    x = (((((((7.74545014278341407640e-04 * r + 2.27238449892691845833e-02) * r + 2.41780725177450611770e-01) * r +
             1.27045825245236838258e+00) * r + 3.64784832476320460504e+00) * r + 5.76949722146069140550e+00) * r +
          4.63033784615654529590e+00) * r + 1.42343711074968357734e+00) /
        (((((((1.05075007164441684324e-09 * r + 5.47593808499534494600e-04) * r + 1.51986665636164571966e-02) * r +
             1.48103976427480074590e-01) * r + 6.89767334985100004550e-01) * r + 1.67638483018380384940e+00) * r +
          2.05319162663775882187e+00) * r + 1.0);
  } else {
    r -= 5.0;
    x = (((((((2.01033439929228813265e-07 * r + 2.71155556874348757815e-05) * r + 1.24266094738807843860e-03) * r +
             2.65321895265761230930e-02) * r + 2.96560571828504891230e-01) * r + 1.78482653991729133580e+00) * r +
          5.46378491116411436990e+00) * r + 6.65790464350110377720e+00) /
        (((((((2.04426310338993978564e-15 * r + 1.42151175831644588870e-07) * r + 1.84631831751005468180e-05) * r +
             7.86869131145613259100e-04) * r + 1.48753612908506148525e-02) * r + 1.36929880922735805310e-01) * r +
          5.99832206555887937690e-01) * r + 1.0);
  }
  return q < 0.0 ? -x : x;
}

SemidefiniteCholesky semidefinite_cholesky(const Eigen::MatrixXd& cov, double rel_tol) {
  const Eigen::Index n = cov.rows();
  SemidefiniteCholesky out;
  out.L = Eigen::MatrixXd::Zero(n, n);
  out.deterministic.assign(static_cast<std::size_t>(n), false);
  const double max_diag = n > 0 ? cov.diagonal().maxCoeff() : 0.0;
  const double abs_floor = 1e-300 + 1e-15 * rel_tol * max_diag;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double prior = cov(k, k);
    const double cond = prior - out.L.row(k).head(k).squaredNorm();
    if (prior <= abs_floor || cond <= rel_tol * prior) {
      out.deterministic[static_cast<std::size_t>(k)] = true;
      continue;  // column k stays zero
    }
    const double lkk = std::sqrt(cond);
    out.L(k, k) = lkk;
    if (k + 1 < n) {
      const Eigen::Index m = n - k - 1;
      out.L.col(k).tail(m) =
          (cov.col(k).tail(m) - out.L.bottomLeftCorner(m, k) * out.L.row(k).head(k).transpose()) /
          lkk;
    }
    ++out.rank;
  }
  return out;
}

RichtmyerLattice::RichtmyerLattice(int dim) : generator_(std::max(dim, 0)) {
  const std::vector<int> primes = first_primes(dim);
  for (int i = 0; i < dim; ++i) {
    const double s = std::sqrt(static_cast<double>(primes[static_cast<std::size_t>(i)]));
    generator_(i) = s - std::floor(s);
  }
}

void RichtmyerLattice::point(std::int64_t k, const Eigen::VectorXd& shift, double* w) const {
  const double kd = static_cast<double>(k);
  for (Eigen::Index i = 0; i < generator_.size(); ++i) {
    double x = kd * generator_(i) + shift(i);
    x -= std::floor(x);
    w[i] = std::abs(2.0 * x - 1.0);
  }
}

MvnResult mvn_orthant_positive(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov,
                               const MvnOptions& options) {
  return mvn_probability(mean, cov, Eigen::VectorXd::Zero(mean.size()),
                         Eigen::VectorXd::Constant(mean.size(), kInf), options);
}

MvnResult mvn_probability(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov,
                          const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                          const MvnOptions& options) {
  const Eigen::Index n = mean.size();
  if (cov.rows() != n || cov.cols() != n || lower.size() != n || upper.size() != n)
    throw usage_error("mvn_probability: mean, cov, lower and upper sizes disagree");
  if (!mean.allFinite()) throw usage_error("mvn_probability: mean is not finite");
  if (!cov.allFinite()) throw usage_error("mvn_probability: cov is not finite");
  if (options.shifts < 2) throw usage_error("mvn_probability: shifts must be >= 2");
  if (options.initial_points < 1) throw usage_error("mvn_probability: initial_points must be >= 1");
  if (!(options.max_work > 0.0)) throw usage_error("mvn_probability: max_work must be > 0");
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isnan(lower(i)) || std::isnan(upper(i)))
      throw usage_error("mvn_probability: limit " + std::to_string(i) + " is NaN");
    if (lower(i) > upper(i))
      throw usage_error("mvn_probability: lower > upper at " + std::to_string(i));
    if (cov(i, i) < 0.0)
      throw usage_error("mvn_probability: negative variance at " + std::to_string(i));
  }
  const double scale = n > 0 ? cov.cwiseAbs().maxCoeff() : 0.0;
  if (n > 0 && (cov - cov.transpose()).cwiseAbs().maxCoeff() > 1e-10 * (scale + 1e-300))
    throw usage_error("mvn_probability: cov is not symmetric");

  MvnResult result;
  result.dimension = static_cast<int>(n);
  result.status = MvnStatus::Exact;
  if (n == 0) {
    result.probability = 1.0;
    return result;
  }
  for (Eigen::Index i = 0; i < n; ++i)
    if (lower(i) == upper(i)) {  // empty box (a point)
      result.probability = 0.0;
      result.order.resize(static_cast<std::size_t>(n));
      std::iota(result.order.begin(), result.order.end(), 0);
      return result;
    }

  // ---- Priority ordering with the Cholesky factor built alongside (G&B 4.1.3).
  if (!(options.jitter >= 0.0)) throw usage_error("mvn_probability: jitter must be >= 0");
  Eigen::MatrixXd S = cov;  // permuted covariance
  result.jitter_added = options.jitter * cov.diagonal().maxCoeff();
  S.diagonal().array() += result.jitter_added;
  Eigen::VectorXd a = lower - mean, b = upper - mean;
  std::vector<int> perm(static_cast<std::size_t>(n));
  std::iota(perm.begin(), perm.end(), 0);
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(n, n);
  std::vector<bool> det(static_cast<std::size_t>(n), false);
  Eigen::VectorXd ybar = Eigen::VectorXd::Zero(n);  // truncated means used for ordering
  const double tol = options.singular_tolerance;
  auto swap_vars = [&](Eigen::Index i, Eigen::Index j) {
    if (i == j) return;
    S.row(i).swap(S.row(j));
    S.col(i).swap(S.col(j));
    L.row(i).swap(L.row(j));
    std::swap(a(i), a(j));
    std::swap(b(i), b(j));
    std::swap(perm[static_cast<std::size_t>(i)], perm[static_cast<std::size_t>(j)]);
  };
  for (Eigen::Index i = 0; i < n; ++i) {
    if (options.reorder) {
      Eigen::Index best = -1;
      double best_mass = kInf;
      for (Eigen::Index j = i; j < n; ++j) {
        const double cond = S(j, j) - L.row(j).head(i).squaredNorm();
        if (!(cond > tol * S(j, j)) || S(j, j) <= 0.0) continue;  // deterministic: place later
        const double sd = std::sqrt(cond);
        const double shift = L.row(j).head(i).dot(ybar.head(i));
        const double mass = truncated_mass((a(j) - shift) / sd, (b(j) - shift) / sd);
        if (mass < best_mass) {
          best_mass = mass;
          best = j;
        }
      }
      if (best < 0) best = i;  // all remaining are deterministic
      swap_vars(i, best);
    }
    const double cond = S(i, i) - L.row(i).head(i).squaredNorm();
    if (S(i, i) <= 0.0 || !(cond > tol * S(i, i))) {
      if (cond < -1e-6 * (S(i, i) + scale))
        throw numerical_error("mvn_probability: cov is not positive semidefinite");
      det[static_cast<std::size_t>(i)] = true;
      continue;
    }
    const double lii = std::sqrt(cond);
    L(i, i) = lii;
    if (i + 1 < n) {
      const Eigen::Index m = n - i - 1;
      L.col(i).tail(m) =
          (S.col(i).tail(m) - L.bottomLeftCorner(m, i) * L.row(i).head(i).transpose()) / lii;
    }
    ++result.rank;
    // Truncated-normal mean of the new variable (used to rank the next ones).
    const double shift = L.row(i).head(i).dot(ybar.head(i));
    const double alpha = (a(i) - shift) / lii, beta = (b(i) - shift) / lii;
    const double mass = truncated_mass(alpha, beta);
    const double pa = std::isfinite(alpha) ? normal_pdf(alpha) : 0.0;
    const double pb = std::isfinite(beta) ? normal_pdf(beta) : 0.0;
    if (mass > 1e-300) {
      ybar(i) = (pa - pb) / mass;
    } else {
      ybar(i) = std::isfinite(alpha) ? alpha : (std::isfinite(beta) ? beta : 0.0);
    }
  }
  result.order = perm;
  result.rank_deficient = result.rank < n;

  // Every variable deterministic: one indicator, no sampling. Otherwise the
  // integrand lives on [0,1]^n (the last coordinate is unused).
  if (result.rank == 0) {
    bool inside = true;
    for (Eigen::Index i = 0; i < n; ++i) inside = inside && a(i) <= 0.0 && 0.0 <= b(i);
    result.probability = inside ? 1.0 : 0.0;
    return result;
  }
  if (n == 1) {
    result.probability = truncated_mass(a(0) / L(0, 0), b(0) / L(0, 0));
    return result;
  }

  const int dim = static_cast<int>(n);
  const RichtmyerLattice lattice(dim);
  std::mt19937_64 rng(options.seed);
  const int M = options.shifts;
  std::vector<Eigen::VectorXd> shifts(static_cast<std::size_t>(M), Eigen::VectorXd(dim));
  for (auto& s : shifts)
    for (int i = 0; i < dim; ++i) s(i) = uniform_from_bits(rng());
  std::vector<double> sums(static_cast<std::size_t>(M), 0.0);
  Eigen::VectorXd w(dim), y = Eigen::VectorXd::Zero(dim);
  // The integrand at one lattice point.
  auto integrand = [&](void) {
    double prod = 1.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double c = L.row(i).head(i).dot(y.head(i));
      if (det[static_cast<std::size_t>(i)]) {
        if (!(a(i) <= c && c <= b(i))) return 0.0;
        y(i) = 0.0;
        continue;
      }
      const double alpha = (a(i) - c) / L(i, i), beta = (b(i) - c) / L(i, i);
      double mass;
      if (i + 1 < n) {
        y(i) = truncated_draw(alpha, beta, w(i), mass);
      } else {
        mass = truncated_mass(alpha, beta);
      }
      prod *= mass;
      if (prod <= 0.0) return 0.0;
    }
    return prod;
  };

  std::int64_t done = 0;  // points per shift so far
  std::int64_t target = options.initial_points;
  const double work_per_evaluation = 0.5 * static_cast<double>(n) * static_cast<double>(n + 1);
  double mean_est = 0.0, se = 0.0;
  while (true) {
    for (int s = 0; s < M; ++s) {
      double acc = 0.0;
      for (std::int64_t k = done + 1; k <= target; ++k) {
        lattice.point(k, shifts[static_cast<std::size_t>(s)], w.data());
        acc += integrand();
      }
      sums[static_cast<std::size_t>(s)] += acc;
    }
    result.evaluations += (target - done) * M;
    result.work = static_cast<double>(result.evaluations) * work_per_evaluation;
    done = target;
    double m = 0.0;
    for (int s = 0; s < M; ++s) m += sums[static_cast<std::size_t>(s)] / static_cast<double>(done);
    m /= M;
    double v = 0.0;
    for (int s = 0; s < M; ++s) {
      const double d = sums[static_cast<std::size_t>(s)] / static_cast<double>(done) - m;
      v += d * d;
    }
    v /= static_cast<double>(M) * static_cast<double>(M - 1);
    mean_est = m;
    se = std::sqrt(v);
    const double goal = std::max(options.abs_tolerance, options.rel_tolerance * std::abs(m));
    if (3.0 * se <= goal) {
      result.status = MvnStatus::Converged;
      break;
    }
    if (result.evaluations + 2 * done * M > options.max_evaluations ||
        static_cast<double>(result.evaluations + 2 * done * M) * work_per_evaluation > options.max_work) {
      result.status = MvnStatus::MaxEvaluations;
      break;
    }
    target = 2 * done;
  }
  result.probability = std::clamp(mean_est, 0.0, 1.0);
  result.std_error = se;
  result.error = 3.0 * se;
  return result;
}

}  // namespace gpis::grasp
