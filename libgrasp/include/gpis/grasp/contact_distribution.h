#pragma once
// Distribution of the first contact point along a discretised line of action
// (paper Sec. V.A), from the joint Gaussian of f along the line (eq. 9).
//
// Two answers, both reported (issue 5, 3a/3b):
//  * paper_contact_distribution: the paper's formula
//      p(c = gamma(t_k)) ∝ p(f_k = 0) * P(f_j > 0 for all j < k | f_k = 0),
//    the second factor a full MVN orthant probability (Genz-Bretz, no window,
//    limits [0, inf)). It omits the slope factor of a first-passage density,
//    so it differs systematically from sampled first crossings. The paper
//    normalised the weights to sum 1 and so dropped the probability of no
//    contact; we report the normaliser, P(miss) separately, and both the
//    paper's normalisation and the one rescaled to 1 - P(miss).
//  * first_contact_distribution: the exact discrete distribution of the first
//    index with f <= 0, which is what Monte Carlo measures:
//      P(first = k) = P(f_0 > 0, ..., f_{k-1} > 0, f_k <= 0),
//      P(miss)      = P(f_k > 0 for all k).
//    All k come from ONE sequential pass of the Genz-Bretz separation of
//    variables taken in line order (no reordering): for every randomised QMC
//    lattice point the running product of the conditional probabilities
//    P(f_k > 0 | f_0..f_{k-1}) is the prefix probability P(f_0..f_k > 0), so
//    P(first = k) = prefix(k-1) - prefix(k). Cost O(T^2 N).
//
// Near-singular covariance (adjacent points on a line are highly correlated):
// the Cholesky factor in line order is pivot-free and semidefinite
// (semidefinite_cholesky in mvn_cdf.h), after a controlled jitter
// (options.jitter * max variance, default 1e-10, i.e. white noise of 1e-5
// prior standard deviations on f; reported). When the conditional variance of
// f_k given f_0..f_{k-1} is <= singular_tolerance * Var f_k (only reachable with
// jitter 0 or zero prior variance), f_k is treated as the exact linear function
// of the earlier values: its conditional probability of f_k > 0 is 1 or 0 for
// each sample. The number of such steps is reported.
//   Why jitter and not only the deterministic rule: with a smooth (e.g.
// squared-exponential) kernel the conditional variance of f_k given its
// predecessors collapses to ~1e-10 within a few points, yet that tiny
// innovation still carries O(1) information about points further along the
// line (cov(f_i, f_k | f_<k)^2 / Var(f_k | f_<k) can be as large as
// Var(f_i | f_<k)). Dropping such pivots at a loose threshold visibly biased the
// far tail in tests against brute-force sampling; the jitter keeps every pivot
// >= sqrt(jitter) and the factor well conditioned.
//
// Conventions and degenerate cases.
//  * Indices k = 0..T-1 are the line points from the start a to the exit b.
//  * P(first = 0) = P(f(a) <= 0) is the probability that the start point is
//    already inside (or on) the object; it is reported as a contact at the
//    start (the gripper starts in contact) and flagged by starts_inside_likely
//    when it exceeds 1/2. No error is thrown.
//  * Zero variance everywhere: every step is deterministic and the result is
//    the deterministic first crossing (probability 1 at the first k with
//    mean f_k <= 0, or P(miss) = 1).
//  * Every probability is finite and in [0, 1]; probabilities plus P(miss) sum
//    to 1 (exactly, up to round-off, by telescoping).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/mvn_cdf.h"

namespace gpis::grasp {

// How first_contact_distribution integrates (both give P(first = k) for every k in one
// pass, with standard errors over random lattice shifts):
//  * LineOrder: the Genz-Bretz separation of variables in line order (above).
//  * Conditional: conditional Monte Carlo on the low-rank factor f = m + L z of
//    monte_carlo.h (rank r, dropped residual reported as covariance_error). z is
//    rotated so that its first coordinate s lies along L^T 1 (the direction that
//    moves every f_k together): f = a(w) + b s, w the other r - 1 coordinates. Given
//    w, {f_0..f_k > 0} is an interval of s, so P(f_0..f_k > 0 | w) = Phi(hi_k) -
//    Phi(lo_k) exactly for every k in one sweep, and P(first = k | w) telescopes; w is
//    integrated on the shifted Richtmyer lattice (the rest of the f block rotated to
//    decreasing variance first; conditional_line_pass.h). The integrand is continuous in w
//    (the line-order one is close to an indicator for smooth kernels), so its error
//    falls faster, and no bin that sampling can reach comes out exactly 0. The lattice gains
//    little over Monte Carlo here (measured: the same error at equal points on a rank-35
//    line); what does is a control variate per bin, d_k(w) = P(f_{k-1} > 0, f_k <= 0 | w),
//    which equals P(first = k | w) wherever no earlier point can be <= 0 and whose mean is a
//    bivariate normal probability (ContactOptions::control_variates; conditional_line_pass.h).
enum class ContactMethod { LineOrder, Conditional };

// The default is the conditional estimator with an adaptive budget (issue 20): from
// points_per_shift lattice points per shift, the count doubles until the estimate's own
// standard errors meet the tolerances below, or max_points_per_shift is reached (the
// result then says tolerance_met = false). That bounds every call: at most
// shifts * max_points_per_shift lattice points (each with its antithetic).
// Measured (bench_contact_lines, docs/benchmarks.md "Issue 20"): on 40 realistic lines at
// T = 100 this default gave TV <= 1.5e-3 against 10^7-sample Monte Carlo on every line (3.1e-3
// without the control variates); 16 shifts beat 8 at the same number of points and need a
// smaller Student-t widening of the reported standard errors (ContactDistribution).
struct ContactOptions {
  ContactMethod method = ContactMethod::Conditional;
  int shifts = 16;                       // independent random lattice shifts (>= 2)
  std::int64_t points_per_shift = 128;   // lattice points per shift (first round)
  // Total variation implied by the standard errors, 0.5 sqrt(2/pi) (sum_k se_k + se_miss)
  // (the expected TV to the exact distribution if the errors are normal and unbiased):
  // doubling stops once it is <= tv_tolerance (0: no TV criterion).
  double tv_tolerance = 1e-3;
  // And once 3 * max(max_k se_k, se_miss) <= abs_tolerance (0: no such criterion).
  double abs_tolerance = 0.0;
  std::int64_t max_points_per_shift = 1 << 16;
  // Controlled jitter: jitter * max_k Var f_k is added to the diagonal before
  // the line-order Cholesky (reported as jitter_added). See the header comment.
  double jitter = 1e-10;
  double singular_tolerance = 1e-12;     // relative conditional variance treated as zero
  std::uint64_t seed = 1;
  // Conditional: the shifts run on up to this many threads (0: one per core, or 1 inside a
  // worker that set omp_set_num_threads(1)); the result does not depend on it.
  int threads = 0;
  // Conditional: the low-rank factor's pivoted Cholesky stops when every residual variance is
  // <= factor_floor * max variance (monte_carlo.h; reported as covariance_error).
  double factor_floor = 1e-12;
  // Conditional: control variates d_k(w) = P(f_{k-1} > 0, f_k <= 0 | w), whose expectations are
  // bivariate normal probabilities (bivariate_normal_upper), with a regression coefficient per bin
  // (conditional_line_pass.h). Where the line crosses the surface once they equal the integrand,
  // so those bins' error is the closed form's. false: the plain estimator (for comparison).
  bool control_variates = true;
};

struct ContactDistribution {
  Eigen::VectorXd probability;  // T: P(first index with f <= 0 is k)
  // T: standard error over the random shifts, widened by t_{M-1}(0.99865) / 3 for M shifts
  // (1.20 for the default 16) so that |error| <= 3 std_error has probability 99.73 % if the
  // shifts' estimates are normal; ContactOptions' tolerances use the plain one.
  Eigen::VectorXd std_error;
  Eigen::VectorXd prefix;       // T: P(f_0 > 0, ..., f_k > 0)
  double p_miss = 0.0;          // P(all f > 0) = prefix(T-1)
  double p_miss_std_error = 0.0;
  int deterministic_steps = 0;  // steps with zero conditional variance
  double jitter_added = 0.0;    // absolute value added to each variance (LineOrder)
  double covariance_error = 0.0;  // largest dropped residual variance of the factor (Conditional)
  int factor_rank = 0;          // rank of the factor (Conditional)
  int control_bins = 0;         // bins estimated with their control variate (Conditional)
  bool degenerate = false;      // every step deterministic (zero variance along the line)
  bool starts_inside_likely = false;  // P(first = 0) > 1/2
  std::int64_t points_per_shift = 0;
  int shifts = 0;
  // The tolerances of ContactOptions were met (false: stopped at max_points_per_shift;
  // the standard errors still say how far off the estimate may be).
  bool tolerance_met = true;
  // Bins no lattice point reached: reported from an upper bound u as 1e-3 u with standard
  // error u/2, not as an exact 0 (contact_distribution.cpp, fill_unreached_bins); a bin stays 0
  // only when its bound is 0. unreached_mass: their total, taken from the other bins.
  int unreached_bins = 0;
  double unreached_mass = 0.0;
  std::vector<bool> unreached;  // T + 1 (the last: P(miss)); true where the bound was used
  // P(first = k | contact) = probability / (1 - p_miss); all zero when p_miss = 1.
  Eigen::VectorXd conditional_on_contact() const;
  // probability with the unreached bins at 0: the mass the estimator resolved, for deciding
  // whether a line has contact and for weighting gradients (eq. 13).
  Eigen::VectorXd resolved_probability() const;
};

// Upper bounds on the first contact from the marginals alone (T + 1 entries):
//   u_k = min(P(f_k <= 0), min_{j<k} P(f_j > 0)) >= P(first = k),  u_T = min_j P(f_j > 0) >= P(miss).
// A zero variance makes f_k's probabilities 0 or 1. Used by the line refinement's windows and
// for the bins the estimators do not reach.
Eigen::VectorXd first_contact_marginal_bounds(const Eigen::VectorXd& mean_f, const Eigen::VectorXd& var_f);

// The f block of a joint prediction (size checks; throws gpis::Error Usage).
void split_values(const gp::JointPrediction& joint, Eigen::VectorXd& mean_f, Eigen::MatrixXd& cov_f);

ContactDistribution first_contact_distribution(const gp::JointPrediction& joint,
                                               const ContactOptions& options = {});
ContactDistribution first_contact_distribution(const Eigen::VectorXd& mean_f,
                                               const Eigen::MatrixXd& cov_f,
                                               const ContactOptions& options = {});

struct PaperContactDistribution {
  Eigen::VectorXd density_at_zero;    // T: p(f_k = 0), the marginal density at 0
  Eigen::VectorXd prefix_given_zero;  // T: P(f_j > 0, j < k | f_k = 0) (1 for k = 0)
  Eigen::VectorXd prefix_error;       // T: 3-sigma error of prefix_given_zero
  Eigen::VectorXd weight;             // T: density_at_zero * prefix_given_zero (unnormalised)
  double normaliser = 0.0;            // eta = sum_k weight_k
  Eigen::VectorXd probability;        // T: weight / eta, the paper's normalisation (sums to 1)
  Eigen::VectorXd probability_with_miss;  // T: probability * (1 - p_miss)
  double p_miss = 0.0;                // from first_contact_distribution (the paper dropped it)
  double p_miss_std_error = 0.0;
  std::int64_t evaluations = 0;       // MVN integrand evaluations over all k
  double work = 0.0;                  // their work (MvnOptions::max_work bounds the sum)
  int deterministic_points = 0;       // points with zero variance (weight set to 0)
  bool degenerate = false;            // every weight 0: deterministic first crossing used
  bool all_converged = true;          // every MVN CDF met its tolerance (false: a budget stopped one)
};

// The paper's formula: T - 1 MVN orthant CDFs, of dimension up to T - 1. mvn.max_work bounds
// their work together, so a call is bounded whatever T and the tolerance (all_converged
// then says whether each CDF met mvn.abs_tolerance); at least one round of lattice points
// per CDF is always spent.

PaperContactDistribution paper_contact_distribution(const gp::JointPrediction& joint,
                                                    const MvnOptions& mvn = {},
                                                    const ContactOptions& miss_options = {});
PaperContactDistribution paper_contact_distribution(const Eigen::VectorXd& mean_f,
                                                    const Eigen::MatrixXd& cov_f,
                                                    const MvnOptions& mvn = {},
                                                    const ContactOptions& miss_options = {});

}  // namespace gpis::grasp
