#pragma once
// Monte Carlo grasp quality (paper Sec. VII, Table II, Fig. 9): whole shapes drawn from the
// GPIS posterior JOINTLY over the workspace grid (f) and every line of action (f and ∇f), so
// the contacts, normals and the centre of mass of one draw come from the same shape.
//
// Per draw: on each line the contact is the first line point with f <= 0 (as in
// monte_carlo.h), its inward normal n = −∇f/|∇f| there; z = the mean of the grid points with
// f < 0; Q = the signed Ferrari–Canny quality of {c_i, n_i, z, tau}. Outcomes:
//   Contact   — every line touches and the grasp is valid: Q as computed;
//   Miss      — some line has f > 0 at every point: no grasp, Q = miss_quality (default −1);
//   NoObject  — no grid point has f < 0 (no centre of mass): Q = miss_quality;
//   Invalid   — coincident contacts or a zero gradient at a contact: Q = miss_quality.
// E[Q], var Q and the histogram are over ALL draws (the misses count as no grasp), and also
// reported over the Contact draws only. P(force closure) is over all draws.
//
// The joint covariance (G + T_total f-entries, dim x the gradient points' entries) is factorised by
// Cholesky with controlled jitter: none, then 1e-12, 1e-11, ... 1e-4 times the mean variance
// until Eigen's LLT succeeds with a condition number, estimated from the factor's diagonal as
// (max L_ii / min L_ii)^2, of at most kMaxJointCondition (reported); Numerical error beyond that.
// The cap keeps the conditionals given a draw (W = C L^-T) within round-off: a dumbbell jaw's
// joint factorised without jitter at an estimated condition of 1.1e14, and its gradient
// conditional C - W W^T had an eigenvalue of -8e-6 x its variance (docs/benchmarks.md, session 21).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/ferrari_canny.h"
#include "gpis/grasp/line_of_action.h"

namespace gpis::grasp {

// L with L L^T = cov + jitter I (see above). Throws Numerical if no jitter <= 1e-4·mean var works.
inline constexpr double kMaxJointCondition = 1e10;
Eigen::MatrixXd jittered_cholesky(const Eigen::MatrixXd& cov, double* jitter_added = nullptr);
// A root R (R R^T = S) of a small conditional covariance S = C - W W^T (symmetrised), from its
// eigenvalues. Where the conditioning nearly determines the variables, round-off in the
// subtraction leaves S slightly indefinite, and a jitter relative to S's own (near-zero) diagonal
// does not mend that: the box seen by 4 cameras (session 17's model), a jaw tilted 12.6 degrees,
// gave a gradient conditional with eigenvalues -3.2e-9, 1.1e-5, 1.1e-5 against a prior variance
// of 0.033, and `gpis grasp` stopped. Eigenvalues in [-kConditionalRoundOff x reference, 0) are
// set to 0 and counted in *clipped (a gradient's standard deviation changes by at most
// sqrt(1e-6 x reference), 1.8e-4 there, against |grad f| ~ 1); a more negative one is an error
// (Numerical, naming `who`). reference: the largest variance of C.
inline constexpr double kConditionalRoundOff = 1e-6;
Eigen::MatrixXd conditional_root(const Eigen::MatrixXd& S, double reference, const std::string& who,
                                 int* clipped = nullptr);

enum class SampleOutcome : int { Contact = 0, Miss = 1, NoObject = 2, Invalid = 3 };

struct QualityMonteCarloOptions {
  Eigen::Index samples = 1000;
  std::uint64_t seed = 1;
  double miss_quality = -1.0;
  int histogram_bins = 40;
  Eigen::Index chunk = 256;
  FerrariCannyOptions quality;
  double torsion = 0.0;  // soft-finger gamma of every contact (grasp.h); the GraspEvaluation overload uses its spec's
  // Given (dim entries): every draw's Q uses this centre of mass and the grid is not sampled, so
  // the joint is the lines' alone. Force closure does not depend on the centre of mass (a change
  // of the torque's reference point is an invertible linear map of the wrench space), so
  // P(force closure) keeps its meaning; Q and E[Q] are then at this fixed point, and no draw is
  // NoObject. Empty (the default): the centre of mass of each draw, from the grid.
  Eigen::VectorXd center_of_mass{};
  // Per line, the points (ascending indices) whose gradients enter the sampled joint; empty: all
  // of them. A draw whose first contact falls elsewhere gets its gradient there from the
  // conditional given the draw (an extra joint prediction, exact; counted in
  // gradients_conditioned). The GraspEvaluation overload passes each line's normal support,
  // which holds all but 1e-12 of the contact mass.
  std::vector<std::vector<Eigen::Index>> gradient_points{};
  // The joint of the lines alone (no grid), in lines_joint_layout's order for gradient_points,
  // already predicted: used instead of a new prediction when center_of_mass is given. The
  // GraspEvaluation overload passes evaluate_grasp's (EvaluationOptions::keep_lines_joint).
  std::shared_ptr<const gp::JointPrediction> lines_joint{};
  // The draws themselves, already made (lines_joint_layout's order, layout.size() x draws; e.g.
  // this grasp's rows of shapes shared by many grasps, GaussianProcess::sample_joint): used
  // instead of drawing from the joint, their count instead of `samples`. The joint is then
  // predicted (or lines_joint used) only for a gradient outside gradient_points, conditioned on
  // the draw's z = L^{-1} (x - mean) (exact when the draws have the joint's law).
  std::shared_ptr<const Eigen::MatrixXd> draws{};
  // Polled before every chunk of draws: true stops the run with gpis::Cancelled. Empty: never.
  std::function<bool()> cancelled{};
};

struct QualityMonteCarlo {
  Eigen::Index samples = 0;
  Eigen::VectorXd quality;             // per draw (miss_quality for non-Contact outcomes)
  std::vector<SampleOutcome> outcome;  // per draw
  std::vector<Eigen::MatrixXd> contacts, normals;  // per draw: dim x m (zeros unless Contact)
  Eigen::MatrixXd com;                 // dim x draws (zeros for NoObject)
  double mean = 0.0, variance = 0.0;   // over all draws
  double contact_mean = 0.0, contact_variance = 0.0;  // over Contact draws (0 if none)
  double p_force_closure = 0.0, p_miss = 0.0, p_no_object = 0.0, p_invalid = 0.0;
  std::vector<double> histogram_edges;  // bins + 1
  std::vector<long> histogram_counts;   // bins, over all draws
  double jitter_added = 0.0;            // to the joint's factor (0 when the draws were given and none needed it)
  Eigen::Index joint_size = 0;          // dimension of the sampled Gaussian
  bool shared_draws = false;            // the draws were given (QualityMonteCarloOptions::draws)
  long gradients_conditioned = 0;       // contacts outside gradient_points (see the options)
  long conditionals_clipped = 0;        // eigenvalues of those conditionals set to 0 (conditional_root)
};

// The sampled joint's layout: the grid's G points, then the line points without a gradient, then
// those with one (predict_joint(points, gradients_from) gives the gradients of the last columns).
// column[i][k] is line i's point k; gradient_row[i][k] the first of its dim gradient rows, or -1.
struct LinesJointLayout {
  Eigen::MatrixXd points;
  Eigen::Index gradients_from = 0;
  std::vector<std::vector<Eigen::Index>> column, gradient_row;
  Eigen::Index size() const { return points.cols() + (points.cols() - gradients_from) * points.rows(); }
};
// grid: dim x G (G may be 0); gradient_points as QualityMonteCarloOptions' (empty: every point).
LinesJointLayout lines_joint_layout(const std::vector<DiscretisedLine>& lines, const Eigen::MatrixXd& grid,
                                    const std::vector<std::vector<Eigen::Index>>& gradient_points);

// grid: dim x G points for the centre of mass (e.g. CenterOfMass::grid); lines in contact order.
QualityMonteCarlo monte_carlo_quality(const gp::GaussianProcess& gp, const std::vector<DiscretisedLine>& lines,
                                      const Eigen::MatrixXd& grid, double friction,
                                      const QualityMonteCarloOptions& options = {});

struct GraspEvaluation;
// The same over an evaluated grasp: its discretised lines and its centre-of-mass grid.
QualityMonteCarlo monte_carlo_quality(const gp::GaussianProcess& gp, const GraspEvaluation& evaluation,
                                      double friction, const QualityMonteCarloOptions& options = {});

// The evaluated grasp's lines and the gradient points its Monte Carlo uses unless told: each
// line's normal support (all but 1e-12 of its contact mass), or none (every point) when a line
// has no contact mass to go by.
std::vector<DiscretisedLine> evaluation_lines(const GraspEvaluation& evaluation);
std::vector<std::vector<Eigen::Index>> evaluation_gradient_points(const GraspEvaluation& evaluation);

// Over the Contact draws: the fraction with |Q − reference| > bound (0 when there are none).
double bound_violation_fraction(const QualityMonteCarlo& mc, double reference, double bound);

}  // namespace gpis::grasp
