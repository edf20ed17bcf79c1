#pragma once
// The gradient at the first contact given the whole first-crossing event
// (issue 5, item 4; improves on conditioning on f_k = 0 alone):
//   g | first = k  means  grad f(t_k) | f_0 > 0, ..., f_{k-1} > 0, f_k <= 0.
// In the line-order separation of variables f = m + L y (contact_distribution.h)
// every weighted sample path fixes y_0..y_{k-1}; the contact at k truncates y_k
// to y_k < alpha_k. The gradient is jointly Gaussian with the y's:
//   g_k = mu_g + C_k y_{0..k} + e,  C_k = Cov(g_k, f_{0..k}) L_{0..k}^{-T},
//   e ~ N(0, Sigma_gg - C_k C_k^T),
// so the path's conditional mean and second moment of g_k are analytic (the
// truncated-normal moments of y_k). Summing over paths with their SOV weights
// gives the exact first two moments of g | first = k up to (R)QMC error. The
// normal at first contact is then taken as the projected normal of the
// Gaussian with those moments (moment matching; the exact law is a mixture),
// and marginalised over k with the exact first-contact weights (eq. 13).
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/normal_distribution.h"

namespace gpis::grasp {

struct FirstContactGradients {
  ContactDistribution contact;              // the 3b estimate of the same pass (single-round)
  std::vector<GaussianVector> gradient;     // per k: moment-matched Gaussian of g | first = k
  std::vector<bool> defined;                // per k: weight > 0 and moments finite
};

// options.points_per_shift x options.shifts paths (abs_tolerance is ignored: one round;
// always the line-order pass, whatever options.method says).
FirstContactGradients first_contact_gradients(const gp::JointPrediction& joint,
                                              const ContactOptions& options = {});

// Eq. 13 with the gradients above and the pass's own first-contact weights.
NormalDistribution first_contact_normal_distribution(const FirstContactGradients& gradients,
                                                     const DirectionBins& bins);

// The first contact and its normal from one conditional Monte Carlo pass
// (ContactMethod::Conditional, contact_distribution.h) over the joint factor of
// (f, grad f), the factor monte_carlo_first_contact samples. Given the lattice
// coordinates w, f = a(w) + b s and the gradient at line point k is affine in s too,
// g_k = c(w) + d s, so on the interval of s where first = k the inward normal
// n(s) = -g_k / |g_k| sweeps an arc. The bin boundaries it crosses are roots of
// linear equations in s (angle and azimuth edges) or quadratics (polar edges on S^2),
// and each piece's probability is a difference of Phi: P(first = k, n in bin | w) is
// exact, not moment-matched, and summing over k is eq. 13 marginalised over 3b. Only
// w is integrated (lattice and antithetic, `shifts` random shifts; one round of
// options.points_per_shift points, abs_tolerance ignored).
//
// NormalIntegration::GradientNoise (the default) integrates more of it in closed form: the
// lattice covers only the coordinates that move f; given them and s the gradient is Gaussian,
// g_k ~ N(c_k(w) + d_k s, S_k) with S_k = Cov(g_k | f) the same for every w. In 2-D the mass of
// each angle bin (a wedge) is then exact (a Phi-difference, offset-normal quadrature or an
// orthant); in 3-D, whose polar bins are cones, the noise is drawn once in each of 16 (full rank:
// 32) equiprobable strata of N(0, S_k) (unbiased; on one depth view of the box 2-3x fewer
// lattice points for the arcs' TV, E[n] 20-40x closer to Monte Carlo's). s within
// {first = k} is integrated by 2 stratified nodes per evaluation. Its budget is adaptive:
// options.points_per_shift, doubled until estimated_tv <= options.tv_tolerance (0: one round)
// or options.max_points_per_shift. Bin masses are then unbiased
// with a much smaller variance (no gradient noise left to sample) on a lattice of about half
// the dimension; bin_mean places each bin's mass at an estimated mean angle (second order in
// the bin width). Arcs is the pass above (exact given w over the whole joint factor).
enum class NormalIntegration { Automatic, GradientNoise, Arcs };

struct FirstContactNormals {
  ContactDistribution contact;          // 3b from the same pass (joint factor)
  NormalDistribution normals;           // P(n in bin | contact); bin_mean places each piece's
                                        // mass at the normal of its midpoint in s
  Eigen::VectorXd normal_std_error;     // per bin, over the shifts (widened to Student t as
                                        // ContactDistribution::std_error)
  double estimated_tv = 0.0;            // 0.5 sqrt(2/pi) sum_b se_b (plain se): the expected TV
  bool tolerance_met = false;           // GradientNoise: estimated_tv <= options.tv_tolerance
  int zero_gradient_pieces = 0;         // pieces whose gradient vanished (skipped)
  // Where the lattice samples w (its dimension > 0), bins no evaluation reached get no exact 0:
  // they share filled_mass = min(1, 5.8 / n) / 3 (n = 2 x points x shifts evaluations; a region
  // of that measure may be missed by all of them), each with its share as standard error.
  int filled_bins = 0;
  double filled_mass = 0.0;
  // False: no evaluation reached a contact (the line misses, or its contact is rarer than the
  // budget resolves); normals and their errors are then all 0 (see NoContact).
  bool reached = true;
};
// What conditional_first_contact_normals does when no evaluation reached a contact: throw a
// Usage error (the default), or return the result with reached = false for the caller to handle.
enum class NoContact { Throw, Report };
FirstContactNormals conditional_first_contact_normals(const gp::JointPrediction& joint,
                                                      const DirectionBins& bins,
                                                      const ContactOptions& options = {},
                                                      NormalIntegration integration = NormalIntegration::Automatic,
                                                      NoContact no_contact = NoContact::Throw);

// What a conditional normals pass did, for reports (gpis contact, gpis grasp, Python): its
// integration ("gradient noise" or "arcs"), lattice points per shift used, the implied TV of its
// standard errors, whether it met its tolerance, and its fill of the bins no evaluation reached.
struct NormalPassReport {
  bool ran = false;
  std::string integration;
  std::int64_t points_per_shift = 0;
  double estimated_tv = 0.0;
  bool tolerance_met = false;
  int filled_bins = 0;
  double filled_mass = 0.0;
};
// The report of a pass that ran with `integration` (Automatic: gradient noise).
NormalPassReport normal_pass_report(const FirstContactNormals& pass,
                                    NormalIntegration integration = NormalIntegration::Automatic);

}  // namespace gpis::grasp
