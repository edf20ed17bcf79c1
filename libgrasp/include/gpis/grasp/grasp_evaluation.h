#pragma once
// One grasp on a fitted GPIS (paper Sec. V–VI): per line of action the exact discrete
// contact distribution with P(miss), the contact normal distribution (eq. 13), c̄, n̄ and
// their expected deviations; the expected centre of mass z̄ (eq. 14); Q(ḡ) by Ferrari–Canny;
// the Lipschitz bound b (derived form, and the draft's eq. 22 for reference); Q_l = Q(ḡ) − b
// and its normalised variant (Sec. VI.D); and the local bound b_loc (Sec. VI.C).
//
// Centre of mass (eq. 14): z̄ = Σ_x D(x) x / Σ_x D(x) over a regular workspace grid with
// D(x) = Φ(−μ(x)/σ(x)) = P(f(x) < 0) (the indicator μ < 0 where σ = 0). Its spread is
// sampled: `com_samples` joint posterior draws of f on the grid (Cholesky with controlled
// jitter), each giving z = mean of the grid points with f < 0. E|z − z̄| enters the contact
// deviation of the Lipschitz bound, |Δr_i| <= E|c_i − c̄_i| + E|z − z̄| (triangle inequality).
//
// Local bound b_loc (2-D). Parametrise a grasp near ḡ by the arc length t_i of each contact on
// its line, the angle φ_i of each normal from n̄_i and z. The region covered by the
// distributions is the box of two-sided intervals of t_i (from the exact contact distribution
// conditioned on contact) and φ_i (from the binned normal distribution, widened by half a
// bin), times the disc |z − z̄| <= ρ, each at tail mass δ/k (k = 2m + 1 blocks, δ =
// 1 − confidence), so by the union bound the sampled grasp lies in the region with probability
// >= confidence. Within it, |Q(g) − Q(ḡ)| is bounded by the larger of
//  - the linearisation: the gradient of the exact 2-D quality (the active facet's distance) by
//    central differences, times the region's half-widths (Σ_j |∂Q/∂θ_j| max(θ_j^hi − θ̄_j,
//    θ̄_j − θ_j^lo) + |∂Q/∂z| ρ), and
//  - the largest |Q(g) − Q(ḡ)| over the region's vertices (all 2^(2m) corners when m <= 4,
//    times 8 points on the COM circle) and `local_samples` random interior points, which
//    catches a change of the active facet.
// The bound is conditional on contact on every line (misses are reported as P(miss)).
//
// In 3-D the normal's block is the cone of half-angle psi_i about n̄_i that holds all but the
// tail of the binned distribution (one-sided quantile of angle(n̄_i, bin centre) + the bin's
// angular radius), parametrised by two tangent angles in [-psi_i, psi_i]^2; z lies in the ball of
// radius rho; corners are 2^(3m) (m <= 2; else 256 random) times z̄ and the ball's 6 axis points.
// Both take the normals' quantiles over the bins the first-crossing pass resolved
// (NormalDistribution::resolved_probability): the shares of a bound it spreads over the bins it
// never reached (no false zeros) are not where mass was found, and at a ranking's budget (8 x 32
// points) they exceeded the tail: the marker's default grasp got b_loc 9.1 instead of 1.9
// (docs/benchmarks.md, "Issue 20, session 28").
#include <cstdint>
#include <string>
#include <functional>
#include <memory>
#include <vector>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/ferrari_canny.h"
#include "gpis/grasp/first_contact_normals.h"
#include "gpis/grasp/grasp_file.h"
#include "gpis/grasp/grasp_parameters.h"
#include "gpis/grasp/line_refinement.h"
#include "gpis/grasp/lipschitz_bound.h"
#include "gpis/grasp/normal_distribution.h"

namespace gpis::grasp {

struct CenterOfMass {
  Eigen::VectorXd mean;        // z̄ (eq. 14)
  Eigen::MatrixXd grid;        // dim x G grid points
  Eigen::VectorXd occupancy;   // G: D(x) = P(f(x) < 0)
  double expected_area = 0.0;  // Σ D(x) (grid cells)
  double inside_probability = 0.0;  // P(f(z̄) < 0); < 1/2 flags a COM outside the object
  bool outside_likely = false;
  // Spread from joint samples (empty when com_samples = 0 or the grid is too big to sample).
  std::vector<double> sampled_distance;  // sorted |z_s − z̄|
  double expected_deviation = 0.0;       // E|z − z̄| (0 when not sampled)
  int empty_samples = 0;                 // draws with no grid point inside
  double jitter_added = 0.0;
  double radius(double probability) const;  // quantile of |z − z̄| (0 when not sampled)
};

struct EvaluationOptions {
  Eigen::Index points_per_line = 0;  // T; 0: the spec's, else one point per half grid cell
  LineRefinementOptions refinement;  // where the contact can be, finer (3-D by default)
  int com_resolution = 25;           // grid nodes per axis for eq. 14
  int com_samples = 1000;            // draws for the COM spread (0: none)
  Eigen::Index max_com_sample_grid = 4000;  // larger grids are not sampled
  // The default estimator (conditional, adaptive) to the TV a grasp's parameters need: E[c]
  // moves by at most TV x the line's length, and its spread, the normals' weights and P(miss)
  // by O(TV). 5e-3 keeps gpis grasp and rank about as fast as with the line-order passes they
  // had (8 x 256 points; the ranking's 4 x 128).
  ContactOptions contact = [] { ContactOptions c; c.tv_tolerance = 5e-3; c.threads = 1; return c; }();
  DirectionBins bins = [] { DirectionBins b; b.n_angle = 180; return b; }();
  // Each line's normals, by dimension (NormalModel). 2-D: the normal at the first crossing, from
  // the conditional pass over f with the gradient given f in closed form (first_contact_normals.h)
  // with the budget normal_pass. On Table I's 16 lines its E[n] is within 0.16 degrees of 10^6-sample
  // Monte Carlo's at line_distributions' budget (within 0.8 at 16 x 32 to 16 x 128 points), where
  // eq. 13 given f_k = 0 is off by up to 35 degrees and its |E n| by up to 0.58 (docs/table1.md;
  // docs/benchmarks.md, "Issue 20, session 26"). 3-D the same, the gradient's noise given f
  // integrated by strata: on one depth view of the box eq. 13 put the jaw's E[n] 11.7 degrees off
  // 10^6-sample Monte Carlo's, |E n| 0.30 against 0.69; the first crossing within 0.1 degrees
  // (docs/benchmarks.md, "Issue 20, session 28").
  NormalModel normal_model_2d = NormalModel::FirstCrossing;
  NormalModel normal_model_3d = NormalModel::FirstCrossing;
  // The first-crossing pass's budget: lattice points per shift doubling from points_per_shift
  // until the normals' implied TV is <= tv_tolerance (at most max_points_per_shift), single-threaded
  // inside the line threads.
  ContactOptions normal_pass = [] {
    ContactOptions c;
    c.points_per_shift = 64;
    c.tv_tolerance = 1e-2;
    c.max_points_per_shift = 8192;
    c.threads = 1;
    return c;
  }();
  FerrariCannyOptions quality;
  double miss_quality = -1.0;   // the quality of "no grasp" (a line that misses)
  double confidence = 0.99;     // of the local bound
  int local_samples = 2000;     // random interior points of the local region
  std::uint64_t seed = 1;
  // Threads for the lines (each line's refinement, contact distribution and normals on its own
  // thread; the result does not depend on the count). 0: OpenMP's budget, one per core, or 1
  // inside a worker that set omp_set_num_threads(1), as the ranking's workers do.
  int threads = 0;
  // Predict the lines' joint once after their contact distributions (f at every point, grad f at
  // the normal supports, in lines_joint_layout's order): the normals come from it and it is kept
  // in GraspEvaluation::lines_joint, which the Monte Carlo with a fixed centre of mass reuses
  // instead of solving for the same columns again (the ranking by P(force closure)).
  bool keep_lines_joint = false;
  // Polled by evaluate_grasp before the centre of mass, before each line (from the line threads:
  // it must be thread-safe) and before the bounds: true stops it with gpis::Cancelled
  // (gpis/cancelled.h). Empty: never cancelled.
  std::function<bool()> cancelled{};
};

struct LineEvaluation {
  DiscretisedLine line;          // the points used (refined: the windows' points, uneven)
  LineRefinement refinement;
  ContactDistribution contact;   // exact discrete first-contact distribution, P(miss)
  bool missed = false;           // P(miss) = 1: no contact, no normal
  ContactParameters contact_parameters;  // c̄, E|c − c̄| (conditioned on contact)
  NormalModel normal_model = NormalModel::OnZeroValue;  // which normals these are (EvaluationOptions)
  NormalDistribution normals;            // P(n in bin | contact) by that model
  NormalPassReport normal_pass;          // FirstCrossing: what its pass did
  // FirstCrossing asked, its pass reached no contact: these normals are eq. 13's (OnZeroValue).
  bool normal_fallback() const { return normal_pass.ran && normal_model != NormalModel::FirstCrossing; }
  // Eq. 13 weighs each point's gradient by its contact probability: the gradients are predicted
  // only at the points that carry all but kNormalWeightLeftOut of that mass (normal_support).
  // FirstCrossing: every point up to the last of those (the crossing depends on all before it).
  std::vector<Eigen::Index> normal_support;  // those points' indices, ascending
  Eigen::Index normal_points = 0;
  double normal_weight_left_out = 0.0;  // the contact mass of the points left out (<= kNormalWeightLeftOut of it)
  NormalParameters normal_parameters;    // n̄, E|n − n̄|
  bool normal_undefined = false;         // E[n] = 0
};

struct LocalBound {
  bool available = false;   // a valid expected grasp
  std::string reason;       // why not, if not
  double bound = 0.0;       // b_loc
  double linearised = 0.0;
  double sampled = 0.0;
  // One-sided: the largest DECREASE Q(ḡ) − Q(g) over the region (max with the linearisation),
  // so Q(g) >= Q(ḡ) − lower_bound at the stated confidence; what a ranking by the worst case needs.
  double lower_bound = 0.0;
  double confidence = 0.0;
  std::vector<double> t_low, t_mean, t_high;        // per contact, arc length on the line
  std::vector<double> angle_low, angle_high;        // per contact, radians from n̄_i (3-D: -psi_i, psi_i)
  double com_radius = 0.0;
  Eigen::VectorXd gradient;  // ∂Q/∂(t_1, φ_1, ..., t_m, φ_m, z) at ḡ (3-D: t_i, alpha_i, beta_i per contact)
};

struct GraspEvaluation {
  GraspSpec spec;
  std::vector<LineEvaluation> lines;
  CenterOfMass com;
  bool expected_valid = false;  // every line has contact and ḡ validates
  std::string status;           // "ok", or why ḡ is undefined (its quality is then miss_quality)
  Grasp expected;               // ḡ = {c̄_i, n̄_i, z̄, tau}
  std::vector<ContactDeviation> deviations;
  LipschitzBoundResult lipschitz;        // derived form
  LipschitzBoundResult lipschitz_paper;  // the draft's eq. 22
  double expected_quality = 0.0;         // Q(ḡ) (miss_quality when undefined)
  double lower_quality = 0.0;            // Q_l = Q(ḡ) − b
  double local_lower_quality = 0.0;      // Q(ḡ) − b_loc (2-D)
  LocalBound local;
  double p_miss_max = 0.0;  // max_i P(miss_i) <= P(some line misses) <= min(1, Σ_i P(miss_i))
  double p_miss_union = 0.0;
  std::shared_ptr<const gp::JointPrediction> lines_joint;  // with keep_lines_joint (and contact on every line)
};

// eq. 14 on a regular `resolution`^dim grid spanning the workspace.
CenterOfMass expected_center_of_mass(const gp::GaussianProcess& gp, const Workspace& workspace,
                                     const EvaluationOptions& options = {});

// The most contact mass that eq. 13's mixture may leave out, relative to the total: it moves
// the normal distribution by at most this in total variation, 1000x below the contact
// estimate's own (EvaluationOptions::contact.tv_tolerance). At 1e-12 (until issue 20) the
// conditional estimator's far tails and the unreached bins' fill made a refined 3-D line of
// the box predict gradients at 97 points, where the line-order pass's 17 carried the contact.
inline constexpr double kNormalWeightLeftOut = 1e-6;

// The points (ascending) whose weights hold all but at most `left_out` x their sum: the smallest
// weights are dropped while their running sum stays within it; `dropped` gets that sum.
std::vector<Eigen::Index> normal_support(const Eigen::VectorXd& weights, double left_out, double* dropped = nullptr);

// `points` is the even discretisation's T, refined when `refine` (see LineRefinementOptions).
LineEvaluation evaluate_line(const gp::GaussianProcess& gp, const Workspace& workspace,
                             const LineOfAction& line, Eigen::Index points, const EvaluationOptions& options = {},
                             bool refine = false);

// Whether evaluate_grasp refines the lines of `spec` under `options`.
bool refines_lines(const GraspSpec& spec, const EvaluationOptions& options);

// Everything above; `com` may be given (e.g. shared by many candidate grasps).
GraspEvaluation evaluate_grasp(const gp::GaussianProcess& gp, const GraspSpec& spec,
                               const EvaluationOptions& options = {}, const CenterOfMass* com = nullptr);

// The default T for a spec: the spec's, else options', else one point per half grid cell
// (grid = com_resolution nodes per axis) along the longest line.
Eigen::Index points_per_line(const GraspSpec& spec, const EvaluationOptions& options);

// The local bound alone (exposed for tests).
LocalBound local_bound(const Grasp& expected, const std::vector<LineEvaluation>& lines,
                       const CenterOfMass& com, const EvaluationOptions& options);

}  // namespace gpis::grasp
