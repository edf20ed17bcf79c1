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

struct RankedCandidate {
  int index = 0;              // in the candidate list
  double score = 0.0;         // by the criterion; higher is better
  double expected_quality = 0.0, lower_quality = 0.0, local_lower_quality = 0.0, bound = 0.0, local_bound = 0.0;
  double p_miss_max = 0.0;
  double mc_mean = 0.0, mc_p_force_closure = 0.0;  // only for the Monte Carlo criteria (pfc: E[Q] at the expected centre of mass)
  bool valid = false;         // an expected grasp exists (every line touches); invalid ones rank last
  std::string status;         // the evaluation's status, or "failed"
  // A numerical failure of this candidate's evaluation (its lines' joint too ill-conditioned, say):
  // the message, the scores left 0, ranked after every other candidate.
  bool failed = false;
  std::string error;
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

// The lighter evaluation settings `gpis rank` uses for many candidates: 2.5° normal bins,
// 4 x 128 lattice points per line, 200 interior points for b_loc, 500 COM draws.
EvaluationOptions ranking_evaluation_options(std::uint64_t seed);

struct RankOptions {
  RankCriterion criterion = RankCriterion::LowerQuality;
  int threads = 2;
  EvaluationOptions evaluation;
  QualityMonteCarloOptions monte_carlo;  // for ExpectedQuality / ForceClosure
  std::function<void(long done, long total)> progress;  // called from the calling thread
  // Polled before every candidate, from the worker threads (thread-safe; may be empty). Once it
  // returns true the workers stop and rank_candidates throws gpis::Cancelled.
  std::function<bool()> cancelled;
};

// Best first: for ql/qloc the valid candidates first, then by score (ties by index); failed
// candidates last. Deterministic for a seed, whatever the thread count. A Numerical error in one
// candidate's evaluation is recorded in it (RankedCandidate::failed) and the others go on; every
// other error stops the ranking, its message prefixed "candidate i: " (the lowest such i); a
// Numerical error if every candidate failed.
std::vector<RankedCandidate> rank_candidates(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                             const RankOptions& options);

// One candidate as rank_candidates evaluates it (its seeds: the options' + index), sharing `com`.
RankedCandidate rank_candidate(const gp::GaussianProcess& gp, const GraspSpec& spec, int index, const RankOptions& options,
                               const CenterOfMass& com);

namespace detail {
// rank_candidates over candidates 0..n-1 evaluated by `evaluate` (rank_candidate, or a test's).
std::vector<RankedCandidate> rank_candidates_with(long n, const RankOptions& options,
                                                  const std::function<RankedCandidate(int)>& evaluate);
}  // namespace detail

}  // namespace gpis::grasp
