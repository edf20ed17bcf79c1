// Candidate grasps and their multi-threaded ranking (see grasp_candidates.h).
#include "gpis/grasp/grasp_candidates.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/grasp/quality_monte_carlo.h"
#include "gpis/solvers/blas_threads.h"
#include "gpis/solvers/sparse_cholmod.h"
#include "parallel_blocks.h"

namespace gpis::grasp {

std::vector<GraspSpec> antipodal_candidates(const Workspace& workspace, const Eigen::Vector2d& box_lower,
                                            const Eigen::Vector2d& box_upper, int count, double friction,
                                            std::uint64_t seed) {
  workspace.validate();
  if (workspace.dim() != 2) throw usage_error("antipodal candidates: 2-D workspaces only");
  if (count < 1) throw usage_error("antipodal candidates: --candidates must be >= 1");
  const Eigen::Vector2d centre = 0.5 * (box_lower + box_upper);
  const double half = 0.5 * (box_upper - box_lower).norm();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(0.0, 3.14159265358979323846), offset(-half, half);
  std::vector<GraspSpec> out;
  int attempts = 0;
  while (static_cast<int>(out.size()) < count) {
    if (++attempts > 100 * count) throw numerical_error("antipodal candidates: the workspace leaves no room for lines");
    const double th = angle(rng), s = offset(rng);
    const Eigen::Vector2d u(std::cos(th), std::sin(th)), perp(-u.y(), u.x());
    const Eigen::Vector2d p = centre + s * perp;
    if (!workspace.contains(p)) continue;
    GraspSpec spec;
    spec.friction = friction;
    spec.workspace = workspace;
    bool ok = true;
    for (const double sign : {1.0, -1.0}) {
      const Eigen::VectorXd dir = sign * u;  // the line heads along dir and passes through p
      LineOfAction back{p, -dir};
      const double r = exit_distance(workspace, back);
      if (!(r > 1e-6)) ok = false;
      spec.lines.push_back({Eigen::VectorXd(p - (1.0 - 1e-9) * r * dir), dir});
    }
    if (!ok) continue;
    try {
      spec.validate("candidate");
    } catch (const Error&) {
      continue;
    }
    out.push_back(spec);
  }
  return out;
}

void object_bounding_box(const gp::GaussianProcess& gp, const Workspace& workspace, int resolution,
                         Eigen::Vector2d& lower, Eigen::Vector2d& upper) {
  EvaluationOptions o;
  o.com_resolution = resolution;
  o.com_samples = 0;
  const auto com = expected_center_of_mass(gp, workspace, o);
  const Eigen::VectorXd mu = gp.predict_mean(com.grid);
  bool any = false;
  lower = workspace.upper.head<2>();
  upper = workspace.lower.head<2>();
  for (Eigen::Index k = 0; k < mu.size(); ++k)
    if (mu[k] < 0) {
      lower = lower.cwiseMin(com.grid.col(k).head<2>());
      upper = upper.cwiseMax(com.grid.col(k).head<2>());
      any = true;
    }
  if (!any) throw numerical_error("ranking: the GPIS mean is positive everywhere on the grid (no object)");
}

void set_candidate_points(std::vector<GraspSpec>& candidates, int given) {
  if (given < 0 || given == 1) throw usage_error("points per line: expected 0 (the default) or at least 2, got " + std::to_string(given));
  for (auto& c : candidates)
    if (c.points_per_line == 0) c.points_per_line = given > 0 ? given : (c.dim() == 3 ? 0 : kCandidatePoints2d);
}

EvaluationOptions ranking_evaluation_options(std::uint64_t seed) {
  EvaluationOptions o;
  o.seed = seed;
  o.local_samples = 200;
  o.bins.n_angle = 72;
  o.com_samples = 500;
  // The first-crossing normals at a ranking's budget: one round of 8 shifts x 32 lattice points
  // (a single grasp's adapts from 16 x 64; docs/benchmarks.md, "Issue 20, sessions 26 and 28").
  o.normal_pass.shifts = 8;
  o.normal_pass.points_per_shift = 32;
  o.normal_pass.tv_tolerance = 0.0;
  return o;
}

EvaluationOptions screening_evaluation_options(const EvaluationOptions& full, RankCriterion criterion) {
  EvaluationOptions o = full;
  o.contact.shifts = 8;
  o.contact.points_per_shift = 32;
  o.contact.tv_tolerance = 0.0;  // with abs_tolerance 0: one round
  o.contact.abs_tolerance = 0.0;
  o.normal_pass.shifts = 4;
  o.normal_pass.points_per_shift = 8;
  o.normal_pass.tv_tolerance = 0.0;
  if (criterion != RankCriterion::LocalLowerQuality) o.local_samples = 0;
  return o;
}

const char* rank_criterion_name(RankCriterion criterion) {
  switch (criterion) {
    case RankCriterion::LowerQuality: return "ql";
    case RankCriterion::LocalLowerQuality: return "qloc";
    case RankCriterion::ExpectedQuality: return "eq";
    case RankCriterion::ForceClosure: return "pfc";
  }
  return "ql";
}

RankCriterion default_rank_criterion(int dim) { return dim == 3 ? RankCriterion::ForceClosure : RankCriterion::LowerQuality; }

RankCriterion parse_rank_criterion(const std::string& text) {
  if (text == "ql") return RankCriterion::LowerQuality;
  if (text == "qloc") return RankCriterion::LocalLowerQuality;
  if (text == "eq") return RankCriterion::ExpectedQuality;
  if (text == "pfc") return RankCriterion::ForceClosure;
  throw usage_error("--by: '" + text + "' is not one of ql (Q_l = Q(ḡ) − b), qloc (Q(ḡ) − b_loc), eq (E[Q]), pfc (P(force closure))");
}

std::optional<RankCriterion> parse_rank_criterion_or_auto(const std::string& text) {
  if (text == "auto") return std::nullopt;
  try {
    return parse_rank_criterion(text);
  } catch (const Error& e) {
    throw usage_error(std::string(e.what()) + ", or auto (ql in 2-D, pfc in 3-D)");
  }
}

namespace {
bool by_monte_carlo(const RankOptions& options) {
  return options.criterion == RankCriterion::ExpectedQuality || options.criterion == RankCriterion::ForceClosure;
}
void validate_rank_options(long n, const RankOptions& options) {
  if (n < 1) throw usage_error("ranking: no candidates");
  if (options.threads < 1) throw usage_error("ranking: --threads must be >= 1");
  if (by_monte_carlo(options) && options.monte_carlo.samples < 1) throw usage_error("ranking: --samples must be >= 1");
  if (!(options.max_miss >= 0.0 && options.max_miss <= 1.0))
    throw usage_error("ranking: --max-miss must be in [0, 1]");
  if (options.shared < 0) throw usage_error("ranking: --shared must be >= 0, got " + std::to_string(options.shared));
  if (options.criterion == RankCriterion::ForceClosure && options.shared > 0 && options.shared_samples < 1)
    throw usage_error("ranking: --shared-samples must be >= 1, got " + std::to_string(options.shared_samples));
}
}  // namespace

namespace {

void check_screen(const gp::GaussianProcess& gp, const GraspSpec& spec, const Eigen::VectorXd& com, int samples, int cast_points) {
  spec.validate("screen");
  const int d = gp.data().dim;
  if (spec.dim() != d) throw usage_error("screen: the grasp is " + std::to_string(spec.dim()) + "-D, the GPIS " + std::to_string(d) + "-D");
  if (samples < 1) throw usage_error("screen: samples must be >= 1");
  if (cast_points < 2) throw usage_error("screen: cast points must be >= 2");
  if (com.size() != d || !com.allFinite()) throw usage_error("screen: the centre of mass needs " + std::to_string(d) + " finite coordinates");
}

// The screen's first stage: each line's contact where the posterior mean first crosses 0.
ForceClosureScreen screen_contacts(const gp::GaussianProcess& gp, const GraspSpec& spec, int cast_points) {
  const int d = gp.data().dim;
  const auto m = static_cast<Eigen::Index>(spec.lines.size());
  ForceClosureScreen out;
  out.contacts.resize(d, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const LineOfAction& line = spec.lines[static_cast<std::size_t>(i)];
    const Eigen::VectorXd u = line.direction.normalized();
    const double step = exit_distance(spec.workspace, line) / (cast_points - 1);
    Eigen::MatrixXd points(d, cast_points);
    for (int k = 0; k < cast_points; ++k) points.col(k) = line.start + (step * k) * u;
    const Eigen::VectorXd mu = gp.predict_mean(points);
    int k = 0;
    while (k < cast_points && mu[k] > 0.0) ++k;
    if (k == cast_points) return out;  // this line misses the mean surface
    const double t = k == 0 ? 0.0 : step * (k - 1 + mu[k - 1] / (mu[k - 1] - mu[k]));
    out.contacts.col(i) = line.start + t * u;
  }
  out.crossed = true;
  return out;
}

// The second: P(force closure) from the joint of [f (m), grad f (m d)] at the contacts
// (JointPrediction order), the normals drawn given f = 0 there.
void screen_from_joint(const GraspSpec& spec, const Eigen::VectorXd& com, int samples, std::uint64_t seed,
                       const gp::JointPrediction& joint, ForceClosureScreen& out) {
  const auto d = static_cast<Eigen::Index>(com.size());
  const Eigen::Index m = out.contacts.cols();
  const Eigen::Index g = m * d;
  const Eigen::MatrixXd Lf = jittered_cholesky(joint.cov.topLeftCorner(m, m));
  const Eigen::MatrixXd Sgf = joint.cov.block(m, 0, g, m);
  // A = Sgf Sff^-1 (Sff = Lf Lf^T), by two triangular solves.
  const Eigen::MatrixXd B = Lf.triangularView<Eigen::Lower>().solve(Sgf.transpose());
  const Eigen::MatrixXd A = Lf.transpose().triangularView<Eigen::Upper>().solve(B).transpose();
  const Eigen::VectorXd mean = joint.mean.tail(g) - A * joint.mean.head(m);
  Eigen::MatrixXd cov = joint.cov.bottomRightCorner(g, g) - B.transpose() * B;
  cov = 0.5 * (cov + cov.transpose());
  const Eigen::MatrixXd L = jittered_cholesky(cov, &out.jitter_added);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Grasp grasp;
  grasp.dim = d;
  grasp.friction = spec.friction;
  grasp.torsion = spec.torsion;
  grasp.center_of_mass = com;
  for (Eigen::Index i = 0; i < m; ++i) grasp.contacts.push_back(out.contacts.col(i));
  grasp.normals.assign(static_cast<std::size_t>(m), Eigen::VectorXd::Zero(d));
  long closures = 0;
  Eigen::VectorXd z(g);
  for (int s = 0; s < samples; ++s) {
    for (Eigen::Index r = 0; r < g; ++r) z[r] = normal(rng);
    const Eigen::VectorXd grad = mean + L.triangularView<Eigen::Lower>() * z;
    bool usable = true;
    for (Eigen::Index i = 0; i < m; ++i) {
      const double len = grad.segment(i * d, d).norm();
      if (!(len > 0.0)) usable = false;
      else grasp.normals[static_cast<std::size_t>(i)] = -grad.segment(i * d, d) / len;  // inward
    }
    if (!usable) continue;
    try {
      closures += ferrari_canny(grasp).force_closure;
    } catch (const Error&) {  // coincident contacts: no grasp
    }
  }
  out.p_force_closure = static_cast<double>(closures) / samples;
}

}  // namespace

ForceClosureScreen screen_force_closure(const gp::GaussianProcess& gp, const GraspSpec& spec, const Eigen::VectorXd& com,
                                        int samples, std::uint64_t seed, int cast_points) {
  check_screen(gp, spec, com, samples, cast_points);
  ForceClosureScreen out = screen_contacts(gp, spec, cast_points);
  if (out.crossed) screen_from_joint(spec, com, samples, seed, gp.predict_joint(out.contacts, Eigen::Index{0}), out);
  return out;
}

namespace {

struct PreparedScreen {
  ForceClosureScreen screen;
  gp::JointPrediction joint;
  std::exception_ptr error;
};

// The screens' first stage for grasps first.. first + count - 1 into out[k]: the contacts, then
// their joints, batched where the crossed grasps have the same line count (one at a time
// otherwise, or when the batch fails); each grasp's error kept in its own entry.
void prepare_screens(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& specs, Eigen::Index first, Eigen::Index count,
                     const Eigen::VectorXd& com, int samples, int cast_points, std::vector<PreparedScreen>& out) {
  std::vector<std::size_t> crossed;
  for (Eigen::Index k = first; k < first + count; ++k) {
    auto& p = out[static_cast<std::size_t>(k)];
    try {
      check_screen(gp, specs[static_cast<std::size_t>(k)], com, samples, cast_points);
      p.screen = screen_contacts(gp, specs[static_cast<std::size_t>(k)], cast_points);
      if (p.screen.crossed) crossed.push_back(static_cast<std::size_t>(k));
    } catch (...) {
      p.error = std::current_exception();
    }
  }
  const auto lines = crossed.empty() ? Eigen::Index{0} : out[crossed.front()].screen.contacts.cols();
  bool batched = !crossed.empty() && std::all_of(crossed.begin(), crossed.end(), [&](std::size_t k) {
    return out[k].screen.contacts.cols() == lines;
  });
  if (batched) try {
      Eigen::MatrixXd points(gp.data().dim, lines * static_cast<Eigen::Index>(crossed.size()));
      for (std::size_t q = 0; q < crossed.size(); ++q)
        points.middleCols(static_cast<Eigen::Index>(q) * lines, lines) = out[crossed[q]].screen.contacts;
      auto joints = gp.predict_joint_groups(points, lines);
      for (std::size_t q = 0; q < crossed.size(); ++q) out[crossed[q]].joint = std::move(joints[q]);
    } catch (const Error&) {
      batched = false;
    }
  if (!batched)
    for (const std::size_t k : crossed) try {
        out[k].joint = gp.predict_joint(out[k].screen.contacts, Eigen::Index{0});
      } catch (...) {
        out[k].error = std::current_exception();
      }
}

}  // namespace

std::vector<ForceClosureScreen> screen_force_closure(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& specs,
                                                     const Eigen::VectorXd& com, int samples,
                                                     const std::vector<std::uint64_t>& seeds, int cast_points) {
  if (seeds.size() != specs.size()) throw usage_error("screen: one seed per grasp is needed");
  std::vector<PreparedScreen> prep(specs.size());
  prepare_screens(gp, specs, 0, static_cast<Eigen::Index>(specs.size()), com, samples, cast_points, prep);
  std::vector<ForceClosureScreen> out;
  out.reserve(specs.size());
  for (std::size_t k = 0; k < specs.size(); ++k) {
    if (prep[k].error) std::rethrow_exception(prep[k].error);
    out.push_back(prep[k].screen);
    if (out.back().crossed) screen_from_joint(specs[k], com, samples, seeds[k], prep[k].joint, out.back());
  }
  return out;
}

namespace {

// A candidate's own seeds (the options' + its index: thread-independent) and, by P(force
// closure), its lines' joint kept for the Monte Carlo.
EvaluationOptions candidate_evaluation_options(const RankOptions& options, int index) {
  EvaluationOptions eo = options.evaluation;
  eo.seed = options.evaluation.seed + static_cast<std::uint64_t>(index);
  if (options.criterion == RankCriterion::ForceClosure) eo.keep_lines_joint = true;
  return eo;
}

QualityMonteCarloOptions candidate_monte_carlo_options(const RankOptions& options, int index, const CenterOfMass& com) {
  auto mo = options.monte_carlo;
  mo.seed = options.monte_carlo.seed + static_cast<std::uint64_t>(index);
  // P(force closure) does not depend on the centre of mass: the lines' joint alone, with
  // the expected one (quality_monte_carlo.h). E[Q] samples it with the shapes.
  if (options.criterion == RankCriterion::ForceClosure) mo.center_of_mass = com.mean;
  return mo;
}

// The entry of an evaluated candidate, without the Monte Carlo's fields and the score.
RankedCandidate evaluated_candidate(const GraspEvaluation& ev, int index, const RankOptions& options) {
  RankedCandidate r;
  r.index = index;
  r.status = ev.status;
  r.valid = ev.expected_valid;
  r.expected_quality = ev.expected_quality;
  r.lower_quality = ev.lower_quality;
  r.local_lower_quality = ev.local_lower_quality;
  r.bound = ev.expected_valid ? ev.lipschitz.bound : 0.0;
  r.local_bound = ev.local.available ? ev.local.bound : 0.0;
  r.p_miss_max = ev.p_miss_max;
  r.p_miss_union = ev.p_miss_union;
  r.may_miss = !by_monte_carlo(options) && ev.p_miss_union > options.max_miss;
  return r;
}

void take_monte_carlo(RankedCandidate& r, const QualityMonteCarlo& q) {
  r.mc_mean = q.mean;
  r.mc_p_force_closure = q.p_force_closure;
}

void set_score(RankedCandidate& r, RankCriterion criterion) {
  switch (criterion) {
    case RankCriterion::LowerQuality: r.score = r.lower_quality; break;
    case RankCriterion::LocalLowerQuality: r.score = r.local_lower_quality; break;
    case RankCriterion::ExpectedQuality: r.score = r.mc_mean; break;
    case RankCriterion::ForceClosure: r.score = r.mc_p_force_closure; break;
  }
}

}  // namespace

namespace {
// rank_candidate, keeping the evaluation in *kept when given (for the shared shapes).
RankedCandidate evaluate_candidate(const gp::GaussianProcess& gp, const GraspSpec& spec, int index, const RankOptions& options,
                                   const CenterOfMass& com, std::unique_ptr<GraspEvaluation>* kept) {
  auto ev = std::make_unique<GraspEvaluation>(evaluate_grasp(gp, spec, candidate_evaluation_options(options, index), &com));
  RankedCandidate r = evaluated_candidate(*ev, index, options);
  if (by_monte_carlo(options))
    take_monte_carlo(r, monte_carlo_quality(gp, *ev, spec.friction, candidate_monte_carlo_options(options, index, com)));
  set_score(r, options.criterion);
  if (kept) *kept = std::move(ev);
  return r;
}
}  // namespace

RankedCandidate rank_candidate(const gp::GaussianProcess& gp, const GraspSpec& spec, int index, const RankOptions& options,
                               const CenterOfMass& com) {
  return evaluate_candidate(gp, spec, index, options, com, nullptr);
}

namespace {

// A shared count's lines: each evaluated line up to the last point of its normal support (which
// holds all but kNormalWeightLeftOut of its contact mass, from the line's start: a draw whose
// first crossing lies beyond reads as a miss, with at most that probability), and the support's
// points with gradients; the whole lines, every point with its gradient, when a line has no
// support (evaluation_gradient_points).
struct SharedCountLines {
  std::vector<DiscretisedLine> lines;
  std::vector<std::vector<Eigen::Index>> gradient_points;
};
SharedCountLines shared_count_lines(const GraspEvaluation& ev) {
  SharedCountLines out;
  out.lines = evaluation_lines(ev);
  out.gradient_points = evaluation_gradient_points(ev);
  for (std::size_t i = 0; i < out.gradient_points.size(); ++i) {
    const auto& support = out.gradient_points[i];
    out.lines[i] = line_prefix(out.lines[i], *std::max_element(support.begin(), support.end()) + 1);
  }
  return out;
}

// By P(force closure): the best options.shared of `ranked` (fully evaluated, best first; their
// evaluations kept) counted again on options.shared_samples shapes drawn jointly over all their
// lines' entries (shared_count_lines, each one's lines_joint_layout: the value-only points
// first, then those with a gradient), and moved to the front in the order of that count; the
// others keep theirs.
void count_best_on_shared_shapes(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                 const std::vector<std::unique_ptr<GraspEvaluation>>& evaluations, const RankOptions& options,
                                 const CenterOfMass& com, std::vector<RankedCandidate>& ranked, RankSummary& summary) {
  const int d = gp.data().dim;
  std::vector<int> best;
  std::vector<LinesJointLayout> layouts(candidates.size());
  std::vector<SharedCountLines> count_lines(candidates.size());
  Eigen::Index entries = 0;
  for (const auto& r : ranked) {
    if (static_cast<int>(best.size()) >= options.shared || r.failed) break;
    const auto u = static_cast<std::size_t>(r.index);
    SharedCountLines lines = shared_count_lines(*evaluations[u]);
    LinesJointLayout layout = lines_joint_layout(lines.lines, Eigen::MatrixXd(d, 0), lines.gradient_points);
    if (entries + layout.size() > kMaxSharedShapeEntries) {
      summary.shapes_note = "the best " + std::to_string(best.size() + 1) + " candidates' lines have more than " +
                            std::to_string(kMaxSharedShapeEntries) + " entries (kMaxSharedShapeEntries)";
      break;
    }
    entries += layout.size();
    layouts[u] = std::move(layout);
    count_lines[u] = std::move(lines);
    best.push_back(r.index);
  }
  if (best.size() < 2) {
    if (summary.shapes_note.empty()) summary.shapes_note = "fewer than 2 candidates to share shapes";
    return;
  }
  // The observations' own factor is part of the shapes' (their block of the prior is A): when it
  // alone takes half the budget, no lines fit (the 4-view sphere: 1.1e8 with 2 jaws).
  const auto* sparse = dynamic_cast<const solvers::SparseCholmod*>(&gp.solver());
  const double n_obs = static_cast<double>(gp.data().num_observations());
  const double own_factor = sparse ? sparse->stats().nnz_L : 0.5 * n_obs * (n_obs + 1.0);
  if (own_factor > 0.5 * kMaxSharedFactorEntries) {
    std::ostringstream note;
    note << "the observations' own factor has " << own_factor << " entries, more than half of kMaxSharedFactorEntries ("
         << kMaxSharedFactorEntries << ")";
    summary.shapes_note = note.str();
    return;
  }
  // The shapes' points for the first `count` of best, and each one's layout entries' rows in them.
  std::vector<std::vector<Eigen::Index>> rows(candidates.size());
  gp::JointSampleOptions so;
  so.threads = options.threads;
  so.cancelled = options.cancelled;
  so.max_factor_entries = kMaxSharedFactorEntries;
  const auto draw = [&](std::size_t count, bool analyse_only = false) {
    Eigen::Index values = 0, with_gradient = 0;
    for (std::size_t k = 0; k < count; ++k) {
      const LinesJointLayout& L = layouts[static_cast<std::size_t>(best[k])];
      values += L.gradients_from;
      with_gradient += L.points.cols() - L.gradients_from;
    }
    const Eigen::Index q = values + with_gradient;
    Eigen::MatrixXd Q(d, q);
    Eigen::Index next_value = 0, next_gradient = values;
    for (std::size_t k = 0; k < count; ++k) {
      const auto u = static_cast<std::size_t>(best[k]);
      const LinesJointLayout& L = layouts[u];
      const Eigen::Index P = L.points.cols(), g = L.gradients_from;
      auto& r = rows[u];
      r.assign(static_cast<std::size_t>(L.size()), 0);
      for (Eigen::Index c = 0; c < P; ++c) {
        const Eigen::Index at = c < g ? next_value++ : next_gradient++;
        Q.col(at) = L.points.col(c);
        r[static_cast<std::size_t>(c)] = at;
        if (c >= g)
          for (int a = 0; a < d; ++a) r[static_cast<std::size_t>(P + (c - g) * d + a)] = q + (at - values) * d + a;
      }
    }
    gp::JointSampleOptions o = so;
    o.analyse_only = analyse_only;
    return gp.sample_joint(Q, values, options.shared_samples, options.monte_carlo.seed, o);
  };
  // The factor's size first for the best 2 alone (its symbolic analysis): over the budget, none
  // share (the 4-view sphere: 1.1e8 for 2 jaws through it). Else all, and over the budget the
  // count shrunk by the square root of the excess (the posterior over the lines is nearly dense;
  // at least one fewer each time).
  const auto over = [&](std::size_t tried, double factor) {
    std::ostringstream note;
    note << "the best " << tried << " candidates' shapes need a factor of " << factor << " entries, more than "
         << kMaxSharedFactorEntries << " (kMaxSharedFactorEntries)";
    summary.shapes_note = note.str();
  };
  if (best.size() > 2) {
    const double pair = draw(2, true).factor_entries;
    if (pair > kMaxSharedFactorEntries) {
      over(2, pair);
      return;
    }
  }
  gp::JointSamples shapes = draw(best.size());
  if (shapes.values.cols() == 0 && best.size() > 2) {
    const std::size_t tried = best.size();
    over(tried, shapes.factor_entries);
    const auto fewer = static_cast<std::size_t>(static_cast<double>(tried) * std::sqrt(kMaxSharedFactorEntries / shapes.factor_entries));
    best.resize(std::clamp<std::size_t>(fewer, 2, tried - 1));
    shapes = draw(best.size());
    while (shapes.values.cols() == 0 && best.size() > 2) {
      over(best.size(), shapes.factor_entries);
      best.resize(best.size() - 1);
      shapes = draw(best.size());
    }
  }
  if (shapes.values.cols() == 0) {
    over(best.size(), shapes.factor_entries);
    return;
  }
  entries = 0;
  for (const int i : best) entries += layouts[static_cast<std::size_t>(i)].size();
  std::map<int, RankedCandidate> own;
  for (const auto& r : ranked) own[r.index] = r;
  RankOptions counting = options;
  counting.progress = nullptr;
  auto counted = detail::rank_candidates_with(best, counting, [&](int i) {
    const auto u = static_cast<std::size_t>(i);
    RankedCandidate r = own.at(i);
    r.own_mc_mean = r.mc_mean;
    r.own_p_force_closure = r.mc_p_force_closure;
    auto mo = candidate_monte_carlo_options(options, i, com);
    mo.torsion = candidates[u].torsion;
    mo.gradient_points = count_lines[u].gradient_points;
    mo.draws = std::make_shared<const Eigen::MatrixXd>(shapes.values(rows[u], Eigen::all));
    take_monte_carlo(r, monte_carlo_quality(gp, count_lines[u].lines, Eigen::MatrixXd(d, 0), candidates[u].friction, mo));
    r.shared_shapes = true;
    set_score(r, options.criterion);
    return r;
  });
  std::vector<char> in_best(candidates.size(), 0);
  for (const int i : best) in_best[static_cast<std::size_t>(i)] = 1;
  for (const auto& r : ranked)
    if (!in_best[static_cast<std::size_t>(r.index)]) counted.push_back(r);
  ranked = std::move(counted);
  summary.shared = static_cast<int>(best.size());
  summary.shape_entries = static_cast<long>(entries);
  shapes.values.resize(0, 0);
  summary.shapes = std::move(shapes);
}

}  // namespace

namespace {

// The screen by P(force closure): screen_force_closure of every candidate as its ranked entry.
// The contacts and their joints first, kScreenBatch candidates at a time (one batched prediction
// each, on the ranking's threads); a candidate whose contacts or joint fail keeps its error,
// rethrown where the ranking records or reports it, as without the batches.
std::vector<RankedCandidate> force_closure_screen(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                                  const std::vector<int>& all, const RankOptions& options,
                                                  const RankOptions& phase, const CenterOfMass& com) {
  const auto n = static_cast<long>(candidates.size());
  const int samples = static_cast<int>(options.monte_carlo.samples);
  std::vector<PreparedScreen> prep(static_cast<std::size_t>(n));
  {
    const solvers::BlasThreads blas(1);
    detail::for_blocks(n, kScreenBatch, options.threads, [&](Eigen::Index, Eigen::Index first, Eigen::Index count) {
      omp_set_num_threads(1);  // this thread's OpenMP regions stay serial, as the ranking's workers
      if (options.cancelled && options.cancelled()) return;
      prepare_screens(gp, candidates, first, count, com.mean, samples, kScreenCastPoints, prep);
    });
  }
  if (options.cancelled && options.cancelled()) throw Cancelled("ranking cancelled");
  return detail::rank_candidates_with(all, phase, [&](int i) {
    PreparedScreen& p = prep[static_cast<std::size_t>(i)];
    if (p.error) std::rethrow_exception(p.error);
    ForceClosureScreen sc = p.screen;
    if (sc.crossed)
      screen_from_joint(candidates[static_cast<std::size_t>(i)], com.mean, samples,
                        (options.monte_carlo.seed + static_cast<std::uint64_t>(i)) ^ 0x5c4ee2b1f00dull, p.joint, sc);
    RankedCandidate r;
    r.index = i;
    r.valid = sc.crossed;
    r.score = sc.p_force_closure;
    r.screen_p_force_closure = sc.p_force_closure;
    r.status = sc.crossed ? "screened out" : "screened out: a line does not cross the mean surface";
    return r;
  });
}

// The screen by Q_l or Q(ḡ) - b_loc: every candidate's own evaluation at the screen's budget
// (screening_evaluation_options), its score kept as screen_quality. A candidate without an
// expected grasp there is evaluated at the full budget instead (full[i] = 1) unless its lines'
// P(miss) is 1: a contact too rare for the screen's lattice points reads as a miss, its bins
// only bounded (on the marker, session 27, the unscreened ranking's 13th); a line clear of the
// object has bounds 0.
std::vector<RankedCandidate> quality_screen(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                            const std::vector<int>& all, const RankOptions& options,
                                            const RankOptions& phase, const CenterOfMass& com, std::vector<char>& full) {
  RankOptions coarse = options;
  coarse.evaluation = screening_evaluation_options(options.evaluation, options.criterion);
  full.assign(candidates.size(), 0);
  return detail::rank_candidates_with(all, phase, [&](int i) {
    const GraspSpec& spec = candidates[static_cast<std::size_t>(i)];
    RankedCandidate r = rank_candidate(gp, spec, i, coarse, com);
    if (!r.valid && r.p_miss_max < 1.0) {
      r = rank_candidate(gp, spec, i, options, com);
      full[static_cast<std::size_t>(i)] = 1;  // each thread writes its own candidates' entries
    }
    r.screen_quality = r.score;
    return r;
  });
}

}  // namespace

bool runs_screen(const RankOptions& options, long n) {
  return options.screen > 0 && (options.criterion == RankCriterion::ForceClosure || options.screen < n);
}

std::vector<RankedCandidate> rank_candidates(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                             const RankOptions& options) {
  RankSummary summary;
  return rank_candidates(gp, candidates, options, summary);
}

std::vector<RankedCandidate> rank_candidates(const gp::GaussianProcess& gp, const std::vector<GraspSpec>& candidates,
                                             const RankOptions& options, RankSummary& summary) {
  summary = RankSummary{};
  const auto n = static_cast<long>(candidates.size());
  validate_rank_options(n, options);
  if (options.screen < 0) throw usage_error("ranking: --screen must be >= 0, got " + std::to_string(options.screen));
  if (options.screen > 0 && options.criterion == RankCriterion::ExpectedQuality)
    throw usage_error("ranking: --screen applies to --by pfc, ql and qloc, not eq");
  const CenterOfMass com = expected_center_of_mass(gp, candidates.front().workspace, options.evaluation);
  std::vector<int> all(static_cast<std::size_t>(n));
  for (long i = 0; i < n; ++i) all[static_cast<std::size_t>(i)] = static_cast<int>(i);
  // By P(force closure): whether the best fully evaluated candidates share shapes (their
  // evaluations kept for it).
  bool share = false;
  if (options.criterion == RankCriterion::ForceClosure && options.shared > 0) {
    std::string why;
    share = gp.samples_jointly(&why);
    summary.shapes_note = why;
  }
  std::vector<std::unique_ptr<GraspEvaluation>> evaluations(share ? candidates.size() : 0);
  const auto full_kept = [&](int i) {
    return evaluate_candidate(gp, candidates[static_cast<std::size_t>(i)], i, options, com,
                              share ? &evaluations[static_cast<std::size_t>(i)] : nullptr);
  };
  if (!runs_screen(options, n)) {
    auto ranked = detail::rank_candidates_with(all, options, full_kept);
    if (share) count_best_on_shared_shapes(gp, candidates, evaluations, options, com, ranked, summary);
    return ranked;
  }

  // Screen every candidate, then evaluate the best `screen` of them fully.
  const long chosen_count = std::min<long>(options.screen, n);
  RankOptions phase = options;
  if (options.progress) phase.progress = [&](long done, long) { options.progress(done, n + chosen_count); };
  std::vector<char> evaluated_fully;  // by the quality screen (quality_screen)
  const std::vector<RankedCandidate> screened = options.criterion == RankCriterion::ForceClosure
                                                    ? force_closure_screen(gp, candidates, all, options, phase, com)
                                                    : quality_screen(gp, candidates, all, options, phase, com, evaluated_fully);
  std::vector<int> chosen;
  std::vector<const RankedCandidate*> screen_of(static_cast<std::size_t>(n), nullptr);
  for (const auto& r : screened) {
    screen_of[static_cast<std::size_t>(r.index)] = &r;
    if (!r.failed && static_cast<long>(chosen.size()) < chosen_count) chosen.push_back(r.index);
  }
  if (options.progress) phase.progress = [&](long done, long) { options.progress(n + done, n + chosen_count); };
  auto ranked = detail::rank_candidates_with(chosen, phase, [&](int i) {
    const auto u = static_cast<std::size_t>(i);
    return !evaluated_fully.empty() && evaluated_fully[u] ? *screen_of[u] : full_kept(i);
  });
  if (share) count_best_on_shared_shapes(gp, candidates, evaluations, options, com, ranked, summary);
  for (auto& r : ranked) {
    r.screen_p_force_closure = screen_of[static_cast<std::size_t>(r.index)]->screen_p_force_closure;
    r.screen_quality = screen_of[static_cast<std::size_t>(r.index)]->screen_quality;
  }
  // Fully evaluated (best first), then the screened-out ones by their screen score, then every
  // failed one by index.
  std::vector<RankedCandidate> failed;
  std::vector<RankedCandidate> out;
  for (auto& r : ranked) (r.failed ? failed : out).push_back(std::move(r));
  std::vector<char> taken(static_cast<std::size_t>(n), 0);
  for (const int i : chosen) taken[static_cast<std::size_t>(i)] = 1;
  for (const auto& r : screened) {
    if (taken[static_cast<std::size_t>(r.index)]) continue;
    if (r.failed) {
      failed.push_back(r);
      continue;
    }
    RankedCandidate left = r;
    left.screened_out = true;
    left.valid = false;
    if (options.criterion == RankCriterion::ForceClosure)
      left.score = 0.0;
    else
      left.status = "screened out (" + r.status + (evaluated_fully[static_cast<std::size_t>(r.index)] ? ")" : " at the screen's budget)");
    out.push_back(left);
  }
  std::stable_sort(failed.begin(), failed.end(), [](const RankedCandidate& a, const RankedCandidate& b) { return a.index < b.index; });
  out.insert(out.end(), failed.begin(), failed.end());
  return out;
}

namespace detail {

std::vector<RankedCandidate> rank_candidates_with(const std::vector<int>& indices, const RankOptions& options,
                                                  const std::function<RankedCandidate(int)>& evaluate) {
  const auto n = static_cast<long>(indices.size());
  validate_rank_options(n, options);
  std::vector<RankedCandidate> ranked(static_cast<std::size_t>(n));
  std::atomic<long> next{0}, done{0};
  std::exception_ptr failure;  // a non-numerical error (or one on every candidate) stops the ranking
  long failure_index = n;
  std::mutex failure_mutex;
  const bool mc = by_monte_carlo(options);
  auto stop_with = [&](long i, std::exception_ptr e) {
    std::lock_guard<std::mutex> lock(failure_mutex);
    if (i < failure_index) {  // the lowest index, whatever the thread count
      failure = std::move(e);
      failure_index = i;
    }
    next = n;
  };
  auto work = [&]() {
    omp_set_num_threads(1);  // this thread's OpenMP regions (kernel assembly) stay serial
    for (long i = next++; i < n; i = next++) {
      if (options.cancelled && options.cancelled()) {
        next = n;
        break;
      }
      auto& r = ranked[static_cast<std::size_t>(i)];
      const int index = indices[static_cast<std::size_t>(i)];
      try {
        r = evaluate(index);
      } catch (const Error& e) {
        if (e.category() != ErrorCategory::Numerical) {
          stop_with(i, std::make_exception_ptr(Error(e.category(), "candidate " + std::to_string(index) + ": " + e.what())));
        } else {  // this candidate's model is degenerate: recorded, ranked last, the others go on
          r = RankedCandidate{};
          r.index = index;
          r.failed = true;
          r.status = "failed";
          r.error = e.what();
        }
      } catch (const Cancelled&) {
        stop_with(i, std::current_exception());
      } catch (const std::exception& e) {
        stop_with(i, std::make_exception_ptr(std::runtime_error("candidate " + std::to_string(index) + ": " + e.what())));
      }
      ++done;
    }
  };
  // Parallelism is across candidates: BLAS runs single-threaded in every worker (restored after),
  // as in a batch. Workers sharing OpenBLAS's threads were slower on 2 threads than on 1.
  const solvers::BlasThreads blas(1);
  std::vector<std::thread> pool;
  for (int t = 1; t < options.threads; ++t) pool.emplace_back(work);
  const auto stopped = [&] {
    std::lock_guard<std::mutex> lock(failure_mutex);
    return static_cast<bool>(failure);
  };
  if (options.progress) {
    // The calling thread reports progress and works too (progress between candidates).
    std::thread reporter_free_worker(work);
    while (done.load() < n && !stopped() && !(options.cancelled && options.cancelled())) {
      options.progress(done.load(), n);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    reporter_free_worker.join();
  } else {
    work();
  }
  for (auto& t : pool) t.join();
  if (options.cancelled && options.cancelled()) throw Cancelled("ranking cancelled");
  if (failure) std::rethrow_exception(failure);
  if (std::all_of(ranked.begin(), ranked.end(), [](const RankedCandidate& r) { return r.failed; }))
    throw numerical_error("ranking: every candidate failed; candidate " + std::to_string(ranked.front().index) + ": " +
                          ranked.front().error);
  if (options.progress) options.progress(n, n);
  const bool by_bound = !mc;
  std::stable_sort(ranked.begin(), ranked.end(), [by_bound](const RankedCandidate& a, const RankedCandidate& b) {
    if (a.failed != b.failed) return b.failed;
    if (by_bound && a.valid != b.valid) return a.valid;
    if (by_bound && a.may_miss != b.may_miss) return b.may_miss;
    return a.score > b.score || (a.score == b.score && a.index < b.index);
  });
  return ranked;
}

}  // namespace detail

}  // namespace gpis::grasp
