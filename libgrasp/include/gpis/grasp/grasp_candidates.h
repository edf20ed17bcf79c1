#pragma once
// Candidate grasps on one object and their ranking (issue 6, item 7).
//
// Antipodal candidates (2-D): a direction angle θ uniform in [0, π) and an offset s uniform in
// [−h, h] across the object's bounding box (h = half its diagonal), seeded. The two lines run
// along ±u(θ) through the point p = centre + s u⊥ of the box, each starting where the line
// through p enters the workspace (1e-9 of the length inside) and heading towards p.
//
// Ranking evaluates every candidate with evaluate_grasp (sharing one centre of mass) on
// `threads` std::threads. GaussianProcess predictions are const; the kernel assembly inside
// predict_joint uses OpenMP, so every worker sets omp_set_num_threads(1) for itself, and OpenBLAS
// runs on one thread while the workers run (solvers::BlasThreads, restored afterwards).
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/quality_monte_carlo.h"

namespace gpis::grasp {

std::vector<GraspSpec> antipodal_candidates(const Workspace& workspace, const Eigen::Vector2d& box_lower,
                                            const Eigen::Vector2d& box_upper, int count, double friction,
                                            std::uint64_t seed);

// The bounding box of {x on the grid : μ(x) < 0}; Numerical error if there is none.
void object_bounding_box(const gp::GaussianProcess& gp, const Workspace& workspace, int resolution,
                         Eigen::Vector2d& lower, Eigen::Vector2d& upper);

enum class RankCriterion { LowerQuality, LocalLowerQuality, ExpectedQuality, ForceClosure };
RankCriterion parse_rank_criterion(const std::string& text);  // ql | qloc | eq | pfc; throws Usage
// The same or auto (nullopt: default_rank_criterion of the data's dimension, once it is known),
// as `gpis rank --by` and Python's rank(by=) take it; throws Usage naming all five.
std::optional<RankCriterion> parse_rank_criterion_or_auto(const std::string& text);
const char* rank_criterion_name(RankCriterion criterion);     // ql | qloc | eq | pfc
// The criterion `gpis rank` and Python's rank() use unless told: Q_l in 2-D, P(force closure) in
// 3-D. A 3-D candidate's Q_l needs its full evaluation (refined lines, the soft-finger Lipschitz
// bound), with no screen that saves time: 300 jaws on the box seen by 4 cameras took 189 s by ql,
// where 1000 take 40-55 s by pfc with its screen (docs/benchmarks.md, sessions 22 and 27); and a
// parallel jaw is judged by the share of shapes it holds (issue 17).
RankCriterion default_rank_criterion(int dim);

struct RankedCandidate {
  int index = 0;              // in the candidate list
  double score = 0.0;         // by the criterion; higher is better
  double expected_quality = 0.0, lower_quality = 0.0, local_lower_quality = 0.0, bound = 0.0, local_bound = 0.0;
  double p_miss_max = 0.0;     // max_i P(miss_i) <= P(some line misses) <= p_miss_union
  double p_miss_union = 0.0;   // min(1, sum_i P(miss_i))
  // By Q_l or Q(ḡ) - b_loc: p_miss_union > RankOptions::max_miss. Those bounds hold given contact
  // on every line; such a candidate ranks after every valid one that touches surely enough.
  bool may_miss = false;
  double mc_mean = 0.0, mc_p_force_closure = 0.0;  // only for the Monte Carlo criteria (pfc: E[Q] at the expected centre of mass)
  // Counted on the shared shapes (RankOptions::shared): mc_* are theirs, own_* its own draws'.
  bool shared_shapes = false;
  double own_mc_mean = 0.0, own_p_force_closure = 0.0;
  bool valid = false;         // an expected grasp exists (every line touches); invalid ones rank last
  std::string status;         // the evaluation's status, or "failed"
  // A numerical failure of this candidate's evaluation (its lines' joint too ill-conditioned, say):
  // the message, the scores left 0, ranked after every other candidate.
  bool failed = false;
  std::string error;
  // With RankOptions::screen by P(force closure): the screen's P(force closure) (-1 when not
  // screened). By Q_l or Q(ḡ) - b_loc: the score at the screen's budget (0 when not screened).
  // screened_out: left out of the full evaluation (valid false; by pfc the scores 0 but the
  // screen's, by ql / qloc the screen's evaluation and score, "screened out (...)").
  double screen_p_force_closure = -1.0;
  double screen_quality = 0.0;
  bool screened_out = false;
};

// Points per line of the candidates whose spec leaves it open (points_per_line = 0): `given` when
// > 0, else kCandidatePoints2d evenly in 2-D (the paper's lines, Tables I and II) and refined lines
// in 3-D (left 0, as `gpis grasp`: where the contact can be, steps of at most 1 mm). With 25 even
// points on a 3-D jaw's lines the Monte Carlo's contact is the first point inside, up to a step
// (2 cm) behind the surface, where the gradient is uncertain: on the box seen by 4 cameras
// P(force closure) of a jaw along y through the centre was 0.1-0.4 that way, 0.965 refined
// (docs/benchmarks.md, session 18).
inline constexpr int kCandidatePoints2d = 25;
void set_candidate_points(std::vector<GraspSpec>& candidates, int given);

// The lighter evaluation settings `gpis rank` uses for many candidates: 5° normal bins, the 2-D
// first-crossing normals from one round of 8 x 32 lattice points, 200 interior points for b_loc,
// 500 COM draws.
EvaluationOptions ranking_evaluation_options(std::uint64_t seed);

// The screen's budget by Q_l or Q(ḡ) - b_loc (RankOptions::screen): `full` with one round of 8 x 32
// lattice points for the contacts and of 4 x 8 for the 2-D first-crossing normals, and no b_loc
// (local_samples 0) unless the criterion is qloc. About 1/4 of a candidate's cost at
// ranking_evaluation_options (docs/benchmarks.md, issue 20, session 27).
EvaluationOptions screening_evaluation_options(const EvaluationOptions& full, RankCriterion criterion);

// A cheap P(force closure) for screening many candidates before the full evaluation: each line's
// contact is fixed where the posterior MEAN first crosses 0 (cast_points evenly along the line
// from its start, linear interpolation), and the normals are drawn from the joint of grad f at
// the contacts given f = 0 there (eqs. 3-4 conditioned on the contacts lying on the surface), as
// often as `samples`; the fraction in force closure (Ferrari-Canny > 0 at `com`, the spec's
// friction and torsion). It leaves out the contact's spread along the line and P(miss): the
// full evaluation of the best screened candidates (RankOptions::screen) puts those back. 0 where
// a line does not cross the mean surface. One joint of m (dim + 1) entries per candidate.
struct ForceClosureScreen {
  double p_force_closure = 0.0;
  bool crossed = false;        // every line crosses the mean surface
  Eigen::MatrixXd contacts;    // dim x m, where the mean crosses (if crossed)
  double jitter_added = 0.0;   // to the conditional's covariance (jittered_cholesky)
};
inline constexpr int kScreenCastPoints = 64;
inline constexpr long kScreenBatch = 128;  // candidates per batched prediction in rank_candidates
ForceClosureScreen screen_force_closure(const gp::GaussianProcess& gp, const GraspSpec& spec, const Eigen::VectorXd& com,
                                        int samples, std::uint64_t seed, int cast_points = kScreenCastPoints);
// The same for many grasps (seeds[k] for grasp k), their contacts' joints predicted in one
// batched call (GaussianProcess::predict_joint_groups): the same contacts and scores as one call
// each, to round-off in the joints, at a fraction of the cost (the sparse back end reads its
// factor once per chunk of 32-128 jaws instead of once per jaw). Throws on the first grasp that fails.
std::vector<ForceClosureScreen> screen_force_closure(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& specs,
                                                     const Eigen::VectorXd& com, int samples,
                                                     const std::vector<std::uint64_t>& seeds, int cast_points = kScreenCastPoints);

// The screens `gpis rank` and Python's rank() use unless told. By P(force closure) the best 50
// by the screen evaluated fully. Measured on 1000 candidates (docs/benchmarks.md, session 21):
// the full ranking's best was the screen's 13th on the dumbbell (4 views) and its 44th on one
// depth view of the box, and the ranking took 37 s instead of 440 s. By Q_l and Q(ḡ) - b_loc in
// 2-D the best 100 at screening_evaluation_options evaluated again at the ranking's: those get
// the very scores of an unscreened ranking (the same seeds), so its best K are the same while the
// screen keeps them among its best 100. On the five bundled 2-D objects, seeds 1-3 (1000
// candidates, session 27), the screened rankings' best 39-98 were the unscreened ones, in 0.3-0.45
// of the time. Not in 3-D, where the screen's budget saves nothing (the box by ql: 236 s against
// 189 s for 300 candidates), and not by E[Q].
inline constexpr int kDefaultScreen = 50;
inline constexpr int kDefaultQualityScreen = 100;
inline int default_screen(RankCriterion criterion, int dim) {
  switch (criterion) {
    case RankCriterion::ForceClosure: return kDefaultScreen;
    case RankCriterion::LowerQuality:
    case RankCriterion::LocalLowerQuality: return dim == 2 ? kDefaultQualityScreen : 0;
    case RankCriterion::ExpectedQuality: break;
  }
  return 0;
}

// The shared shapes' defaults: on one depth view of the box (docs/benchmarks.md, session 30) the
// posterior over the best candidates' lines is nearly dense (20 jaws: 10,326 entries, a factor
// of 5e7 entries, shapes in 9.7 s; 50 jaws: 25,742 entries, 2.1e8, 39 s).
inline constexpr int kDefaultShared = 15;
inline constexpr long kDefaultSharedSamples = 1000;
inline constexpr long kMaxSharedShapeEntries = 8000;
// The most entries of the shapes' prior factor (CHOLMOD's symbolic count, known before the work):
// the 4-view sphere's best 15 (5,488 entries, lines through the object) needed 2.8e8 and 27 s.
inline constexpr double kMaxSharedFactorEntries = 6e7;

struct RankOptions {
  RankCriterion criterion = RankCriterion::LowerQuality;
  int threads = 2;
  // 0 evaluates every candidate fully. M > 0 screens every candidate and evaluates the best M by
  // the screen fully (ties by index); the others follow them in the ranking, by their screen
  // score. By P(force closure) the screen is screen_force_closure (monte_carlo.samples draws
  // each); by Q_l and Q(ḡ) - b_loc each candidate's evaluation at screening_evaluation_options.
  // Not by E[Q] (a Usage error).
  int screen = 0;
  // By Q_l and Q(ḡ) - b_loc: the largest P(some line misses) (its union bound) of a candidate
  // ranked by its score; the others (may_miss) follow every valid one within it. Q_l and b_loc
  // are conditional on contact: unguarded, the stapler's 2nd and 4th best by Q_l (1000 candidates,
  // seed 1) had a line that misses with probability 0.999999 and 0.9997 (docs/benchmarks.md, session 29).
  // 1 keeps the score alone. By E[Q] and P(force closure) the Monte Carlo counts the misses itself.
  double max_miss = 0.01;
  // By P(force closure): the best `shared` fully evaluated candidates (by their own draws) counted
  // again on shared_samples posterior shapes that they all share (GaussianProcess::sample_joint
  // over all their lines; seed monte_carlo.seed), and ranked first by that count (issue 17, item
  // 4): compared on the same shapes. Each one's P(force closure) has the same law either way.
  // Fewer when their lines have more than kMaxSharedShapeEntries entries or the shapes' factor more
  // than kMaxSharedFactorEntries (the best that fit); none
  // when the model cannot draw jointly (GaussianProcess::samples_jointly; RankSummary says why)
  // or shared = 0.
  int shared = kDefaultShared;
  long shared_samples = kDefaultSharedSamples;
  EvaluationOptions evaluation;
  QualityMonteCarloOptions monte_carlo;  // for ExpectedQuality / ForceClosure
  std::function<void(long done, long total)> progress;  // called from the calling thread
  // Polled before every candidate, from the worker threads (thread-safe; may be empty). Once it
  // returns true the workers stop and rank_candidates throws gpis::Cancelled.
  std::function<bool()> cancelled;
};

// What a ranking did beyond its candidates' entries.
struct RankSummary {
  // By P(force closure): how many of the best candidates were counted on shared shapes (0: none;
  // shapes_note says why when it could have been more), and the shapes' facts.
  int shared = 0;
  std::string shapes_note;
  gp::JointSamples shapes;  // values left empty
  long shape_entries = 0;   // their lines' entries (the shapes' rows)
};

// Whether rank_candidates runs a screen for n candidates: screen > 0, and by Q_l or Q(ḡ) - b_loc
// fewer than n to evaluate fully (else every candidate is, without the screen's pass).
bool runs_screen(const RankOptions& options, long n);

// Best first: for ql/qloc the valid candidates first, those within max_miss before those that
// may miss, then by score (ties by index); with a
// screen, the fully evaluated ones, then the screened-out ones by their screen score; by pfc
// with shared shapes (RankOptions::shared) the best fully evaluated ones by their shared count
// first (shared_shapes), then the other fully evaluated ones by their own; failed
// candidates last. Deterministic for a seed, whatever the thread count. A Numerical error in one
// candidate's evaluation is recorded in it (RankedCandidate::failed) and the others go on; every
// other error stops the ranking, its message prefixed "candidate i: " (the lowest such i); a
// Numerical error if every candidate failed.
std::vector<RankedCandidate> rank_candidates(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                             const RankOptions& options);
std::vector<RankedCandidate> rank_candidates(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                             const RankOptions& options, RankSummary& summary);

// One candidate as rank_candidates evaluates it (its seeds: the options' + index), sharing `com`.
RankedCandidate rank_candidate(const gp::GaussianProcess& gp, const GraspSpec& spec, int index, const RankOptions& options,
                               const CenterOfMass& com);

namespace detail {
// rank_candidates over the candidates `indices` (their positions in the candidate list), each
// evaluated by `evaluate` (rank_candidate, the screen, or a test's); error messages name the index.
std::vector<RankedCandidate> rank_candidates_with(const std::vector<int>& indices, const RankOptions& options,
                                                  const std::function<RankedCandidate(int)>& evaluate);
}  // namespace detail

}  // namespace gpis::grasp
