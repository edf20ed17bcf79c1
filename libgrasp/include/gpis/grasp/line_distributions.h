#pragma once
// Everything along one line of action from a fitted GPIS (paper Sec. V): the
// API the grasp-quality code uses.
//   line      the evenly discretised segment [a, b] of the line in the workspace
//   joint     the joint Gaussian of (f, grad f) at the T points (eq. 9)
//   contact   the exact discrete first-contact distribution (3b) with P(miss)
//   paper     the paper's formula (3a), optional (one MVN CDF per t: slow)
//   normals   the inward normal n = -grad f/|grad f| marginalised over 3b (eq. 13).
//             Gradient model: FirstCrossing (default) conditions on the whole
//             first-crossing event (first_contact_normals.h): moment-matched over
//             the line-order pass, or, with contact.method = Conditional, the
//             exact bin probabilities of the conditional pass; OnZeroValue /
//             Unconditioned are the f_k = 0 and the paper's variants.
//   c_bar, E||c - c_bar||, n_bar, E||n - n_bar|| (conditioned on contact)
// Monte Carlo validation (item 7) of all of it: validate_line_distributions.
//
// Controlled jitter: 3b factorises Var(f) + jitter * max Var f (reported as
// contact.jitter_added); the Monte Carlo factor is a low-rank pivoted Cholesky
// that adds none (LineValidation::mc_jitter is 0) and drops a residual variance of
// at most 1e-12 * max variance (LineValidation::mc_covariance_error). A line with P(miss) = 1 (certain miss)
// has no contact or normal parameters: has_contact is false and they are empty.
#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/divergence.h"
#include "gpis/grasp/first_contact_normals.h"
#include "gpis/grasp/grasp_parameters.h"
#include "gpis/grasp/line_of_action.h"
#include "gpis/grasp/normal_distribution.h"

namespace gpis::grasp {

struct LineDistributionOptions {
  Eigen::Index T = 100;         // line points (>= 2)
  ContactOptions contact;       // 3b (and the FirstCrossing pass)
  bool paper_formula = true;    // also compute 3a
  MvnOptions paper_mvn = [] {
    MvnOptions o;
    o.abs_tolerance = 1e-3;
    o.shifts = 8;
    o.initial_points = 64;
    return o;
  }();
  NormalModel normal_model = NormalModel::FirstCrossing;
  // FirstCrossing with contact.method = Conditional: the normals pass (first_contact_normals.h;
  // in 2-D the gradient-noise integration): lattice points per shift of its first round (0:
  // contact.points_per_shift), doubled until the normals' implied TV is <= normal_tv_tolerance
  // (0: one round), at most normal_max_points_per_shift. Measured (bench_contact_lines
  // --normals, docs/benchmarks.md "Issue 20, session 25"): on 40 lines at T = 100 against
  // 10^7-sample Monte Carlo these defaults gave TV <= 5e-3 on every line.
  std::int64_t normal_points_per_shift = 256;
  double normal_tv_tolerance = 3e-3;
  std::int64_t normal_max_points_per_shift = 8192;
  // 3-D (the gradient noise integrated by strata; 648 bins): its first round and tolerance. On
  // one depth view of the box the implied TV was 0.013 at 512 points and 0.007 at 1024, E[n]
  // within 0.06 degrees of 10^6-sample Monte Carlo's at both (docs/benchmarks.md, session 28).
  std::int64_t normal_points_per_shift_3d = 256;
  double normal_tv_tolerance_3d = 1e-2;
  int angle_bins = 72;                 // 2-D normal bins
  int polar_bins = 18, azimuth_bins = 36;  // 3-D normal bins
};

// The options of the FirstCrossing normal pass with contact.method = Conditional
// (conditional_first_contact_normals) in dim-D: options.contact with the normal_* budget.
ContactOptions normal_pass_options(const LineDistributionOptions& options, int dim = 2);

struct LineDistributions {
  DiscretisedLine line;
  gp::JointPrediction joint;
  double min_f_variance = 0.0, max_f_variance = 0.0;  // along the line
  DirectionBins bins;                   // the normal bins
  ContactDistribution contact;          // 3b
  bool has_paper = false;
  PaperContactDistribution paper;       // 3a
  bool has_contact = false;             // 1 - P(miss) > 0
  NormalDistribution normals;           // eq. 13 over 3b (when has_contact)
  // The conditional normals pass (FirstCrossing with contact.method = Conditional), when it ran
  // ("gradient noise"; its tolerance is normal_tv_tolerance, in 3-D normal_tv_tolerance_3d).
  NormalPassReport normal_pass;
  ContactParameters contact_parameters; // c_bar, E||c - c_bar|| (when has_contact)
  NormalParameters normal_parameters;   // n_bar, E||n - n_bar|| (when has_contact and E[n] != 0)
  bool has_normal_parameters = false;
};

// Throws gpis::Error (Usage) for a line that misses the workspace, a zero
// direction, T < 2 or absurd T, a GP of the wrong dimension or not fitted.
LineDistributions line_distributions(const gp::GaussianProcess& gp, const LineOfAction& line,
                                     const Workspace& workspace,
                                     const LineDistributionOptions& options = {});

// Monte Carlo validation (issue 5, item 7): N joint samples, first crossings and
// sampled normals, compared on the same bins (contact: the T points plus a
// "miss" bin; normals: the direction bins, conditioned on contact).
struct LineValidation {
  Eigen::Index samples = 0;
  std::uint64_t seed = 0;
  double mc_jitter = 0.0;
  double mc_covariance_error = 0.0;    // monte_carlo.h: bound on |sampled cov - cov| entrywise
  Eigen::VectorXd contact_histogram;   // T + 1 (last: miss), sums to 1
  Eigen::VectorXd normal_histogram;    // bins, sums to 1 (empty if no sampled contact)
  Eigen::VectorXd normal_mean;         // the sampled unit normals' mean, E[n | contact] (when has_contact)
  Divergence contact_exact;            // p = analytic 3b (+ miss), q = MC
  Divergence contact_paper;            // p = 3a (+ miss), q = MC (when has_paper)
  Divergence normals;                  // p = analytic normals, q = MC (when both exist)
  bool has_contact = false, has_normals = false;
};

LineValidation validate_line_distributions(const LineDistributions& d, Eigen::Index samples,
                                           std::uint64_t seed);

// Contact weights with the miss bin appended: (p_0..p_{T-1}, P(miss)).
Eigen::VectorXd with_miss_bin(const Eigen::VectorXd& probability, double p_miss);

}  // namespace gpis::grasp
