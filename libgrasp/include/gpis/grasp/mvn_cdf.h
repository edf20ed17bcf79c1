#pragma once
// Multivariate normal box probabilities P(lower < X < upper), X ~ N(mean, cov),
// by the Genz-Bretz separation of variables (Genz & Bretz 2009, "Computation of
// Multivariate Normal and t Probabilities", Ch. 4) with randomised quasi-Monte
// Carlo. Used for the second factor of the paper's contact formula (Sec. V.A,
// the MATLAB mvncdf the paper cites) and, in line order, by the exact discrete
// first-contact distribution (contact_distribution.h).
//
// Method.
//  * Variables are reordered by the Genz-Bretz priority rule: at step i the
//    remaining variable with the smallest expected conditional probability
//    (given the truncated means of the variables already placed) goes next.
//  * The Cholesky factor is built in that order without pivots of its own. A
//    conditional variance <= singular_tolerance * (prior variance) marks the
//    variable deterministic given the earlier ones (rank deficiency, handled
//    deliberately and reported): its factor in the integrand is the indicator
//    lower <= conditional value <= upper, i.e. 0 or 1 per sample.
//  * The integrand is sampled on a randomly shifted Richtmyer (Kronecker)
//    lattice z_i = frac(sqrt(p_i)), p_i the i-th prime, with the tent
//    (baker's) periodisation; `shifts` independent uniform shifts give
//    independent unbiased estimates whose spread is the error estimate. The
//    lattice is extensible, so the point count doubles until the error target
//    is met or the budget is used up.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace gpis::grasp {

// Standard normal helpers (accurate in both tails).
double normal_pdf(double x);
double normal_cdf(double x);       // Phi(x), via erfc
double normal_quantile(double p);  // Phi^{-1}(p), AS 241; -inf at 0, +inf at 1; throws Usage outside [0, 1]
// Acklam's rational approximation to Phi^{-1}(p) alone (relative error <= 1.15e-9, no
// refinement, no checks: p must lie in (0, 1)). For mapping lattice points to normals,
// where that error only perturbs the integration rule (the cost of normal_quantile, no checks).
double normal_quantile_approx(double p);
// Student t quantile with `dof` degrees of freedom, for p in [0.5, 1): exact for dof 1 and 2,
// otherwise the Cornish-Fisher expansion in 1/dof of Abramowitz & Stegun 26.7.5 (four terms;
// relative error < 1e-3 at p <= 0.9999 for dof >= 5). Throws Usage for dof < 1 or p outside.
double student_t_quantile(double p, int dof);

// P(X > h, Y > k) for standard normals X, Y with correlation rho in [-1, 1], in closed
// form up to a 20-node Gauss-Legendre rule (absolute error ~1e-15): for |rho| < 0.925
// Sheppard's integral over theta in [0, asin rho]; above, the density integrated from rho to 1
// in x = sqrt(1 - r^2), its singular part exp(-(h-k)^2 / 2x^2) (1 + c x^2 + e x^4) in closed
// form (the route of Drezner & Wesolowsky 1990 and Genz 2004); below -0.925 by reflection.
// Throws Usage for rho outside [-1, 1] or NaN arguments.
double bivariate_normal_upper(double h, double k, double rho);

// P(Z > x) by cubic Hermite interpolation of Q and Q' = -phi tabulated at spacing
// 1/128 on [-8.5, 8.5] (1 and 0 outside, where Q is within 1e-17 of them). Absolute
// error <= 1e-11 (the interpolation bound h^4/384 max|phi^(3)| is ~5e-12), not
// relative: for hot loops that sum probabilities (the conditional line pass), at a
// fraction of erfc's cost. NaN gives NaN.
class NormalTailTable {
 public:
  static const NormalTailTable& instance();
  double upper(double x) const {
    if (!(x > kLow)) return x != x ? x : 1.0;
    if (!(x < -kLow)) return 0.0;
    const double u = (x - kLow) * kInvStep;
    const int i = static_cast<int>(u);
    const double t = u - i, t2 = t * t, t3 = t2 * t;
    const double* q = &value_[static_cast<std::size_t>(i)];
    const double* d = &slope_[static_cast<std::size_t>(i)];
    return (2 * t3 - 3 * t2 + 1) * q[0] + (t3 - 2 * t2 + t) * d[0] + (3 * t2 - 2 * t3) * q[1] + (t3 - t2) * d[1];
  }

 private:
  NormalTailTable();
  static constexpr double kLow = -8.5, kInvStep = 128.0;
  std::vector<double> value_, slope_;  // Q(x_i) and h Q'(x_i), one node past the end
};

// Lower-triangular factor L with L L^T ~= cov, computed in the given order
// without pivoting. When the conditional variance of variable k given
// 0..k-1 is <= rel_tol * cov(k,k) (or cov(k,k) <= abs_floor), column k is set to
// zero and deterministic[k] = true: variable k is then an exact linear function
// of the earlier ones (row k of L still holds the coefficients).
struct SemidefiniteCholesky {
  Eigen::MatrixXd L;
  std::vector<bool> deterministic;
  int rank = 0;
};
SemidefiniteCholesky semidefinite_cholesky(const Eigen::MatrixXd& cov, double rel_tol = 1e-10);

// Randomly shifted Richtmyer lattice point k in [0,1)^dim, before periodisation.
class RichtmyerLattice {
 public:
  explicit RichtmyerLattice(int dim);
  int dim() const { return static_cast<int>(generator_.size()); }
  // w_i = tent(frac(k * z_i + shift_i)), tent(x) = |2x - 1|.
  void point(std::int64_t k, const Eigen::VectorXd& shift, double* w) const;
  const Eigen::VectorXd& generator() const { return generator_; }

 private:
  Eigen::VectorXd generator_;
};

// Uniform [0,1) from a 64-bit engine output (53 random bits), deterministic across platforms.
inline double uniform_from_bits(std::uint64_t bits) {
  return static_cast<double>(bits >> 11) * (1.0 / 9007199254740992.0);
}

struct MvnOptions {
  int shifts = 12;                    // independent random shifts (>= 2)
  std::int64_t initial_points = 256;  // lattice points per shift in the first round
  std::int64_t max_evaluations = 4'000'000;  // total integrand evaluations (all shifts)
  // Work budget: evaluations * n (n + 1) / 2 (an evaluation's multiply-adds in dimension n),
  // summed. It bounds a call whatever its dimension: 2e10 is ~15 s here at n = 200, where
  // max_evaluations alone allows ~80 s. paper_contact_distribution spends it on all its CDFs
  // together. The point count never doubles past either budget (status MaxEvaluations).
  double max_work = 2e10;
  double abs_tolerance = 1e-4;        // target for `error` (3 standard errors)
  double rel_tolerance = 0.0;         // or relative to the probability, whichever is larger
  bool reorder = true;                // Genz-Bretz priority ordering
  double singular_tolerance = 1e-10;  // relative conditional variance treated as zero
  // Controlled jitter: jitter * max variance is added to the diagonal first
  // (0 by default; the paper's contact formula uses 1e-10 because its
  // conditional covariances lose definiteness to round-off). Reported.
  double jitter = 0.0;
  std::uint64_t seed = 1;
};

enum class MvnStatus {
  Converged,        // error <= tolerance
  MaxEvaluations,   // budget used up with error > tolerance (result still valid, error reported)
  Exact,            // no sampling needed (dimension <= 1, or every variable deterministic)
};

struct MvnResult {
  double probability = 0.0;  // in [0, 1]
  double std_error = 0.0;    // standard error of `probability` over the random shifts
  double error = 0.0;        // 3 * std_error (Genz's customary error bound)
  MvnStatus status = MvnStatus::Exact;
  int dimension = 0;
  int rank = 0;              // number of non-deterministic variables
  bool rank_deficient = false;
  std::int64_t evaluations = 0;
  double work = 0.0;         // evaluations * n (n + 1) / 2 (MvnOptions::max_work)
  double jitter_added = 0.0; // absolute value added to each variance
  std::vector<int> order;    // integration order chosen (indices into the input)
};

// P(lower < X < upper) for X ~ N(mean, cov); lower/upper may hold -inf/+inf.
// Throws gpis::Error (Usage) for mismatched sizes, non-finite mean/cov, NaN
// limits, lower > upper, a non-symmetric or negative-diagonal cov; (Numerical)
// if cov is clearly not positive semidefinite.
MvnResult mvn_probability(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov,
                          const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                          const MvnOptions& options = {});

// Orthant probability P(X > 0) (all components), i.e. lower = 0, upper = +inf.
MvnResult mvn_orthant_positive(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov,
                               const MvnOptions& options = {});

}  // namespace gpis::grasp
