// Grasp files, the grasp evaluation (eq. 14, Q(ḡ), b, b_loc), the joint Monte Carlo quality
// and the ranking, on small GPIS fits with fixed hyperparameters (no optimiser: fast, exact).
#include <array>
#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <map>

#include <Eigen/Eigenvalues>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/grasp/antipodal_sampler.h"
#include "gpis/grasp/grasp_candidates.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/grasp_file.h"
#include "gpis/grasp/monte_carlo.h"
#include "gpis/grasp/quality_monte_carlo.h"
#include "grasp/solid_gp.h"

using namespace gpis;
using namespace gpis::grasp;

namespace {

// SDF observations of a disc (radius 1.5) or an annulus (radii 1 and 2) on a 13 x 13 grid over
// [-3, 3]^2; with `half` only the nodes with y <= 0.5 are observed (the far side is uncertain).
gp::GaussianProcess fit_shape(bool annulus, bool half) {
  gp::TrainingData d;
  std::vector<Eigen::Vector2d> xs;
  std::vector<double> ys;
  for (int i = 0; i < 13; ++i)
    for (int j = 0; j < 13; ++j) {
      const Eigen::Vector2d x(-3.0 + 0.5 * i, -3.0 + 0.5 * j);
      if (half && x.y() > 0.5) continue;
      const double r = x.norm();
      xs.push_back(x);
      ys.push_back(annulus ? std::abs(r - 1.5) - 0.5 : r - 1.5);
    }
  d.X.resize(2, static_cast<Eigen::Index>(xs.size()));
  d.y.resize(d.X.cols());
  for (Eigen::Index k = 0; k < d.X.cols(); ++k) {
    d.X.col(k) = xs[static_cast<std::size_t>(k)];
    d.y[k] = ys[static_cast<std::size_t>(k)];
  }
  d.noise_var = Eigen::VectorXd::Constant(d.X.cols(), 1e-3);
  gp::GaussianProcess g(gp::Kernel::Create("se", 2), d);
  Eigen::VectorXd theta = g.log_params();
  theta[0] = std::log(1.0);
  for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(1.0);
  g.set_log_params(theta);
  g.fit();
  return g;
}

Workspace box() {
  Workspace w;
  w.lower = Eigen::Vector2d(-3, -3);
  w.upper = Eigen::Vector2d(3, 3);
  return w;
}

GraspSpec antipodal(double y, double friction = 0.5) {
  GraspSpec s;
  s.friction = friction;
  s.workspace = box();
  s.points_per_line = 31;
  s.lines.push_back({Eigen::Vector2d(-3, y), Eigen::Vector2d(1, 0)});
  s.lines.push_back({Eigen::Vector2d(3, y), Eigen::Vector2d(-1, 0)});
  return s;
}

EvaluationOptions fast_options() {
  EvaluationOptions o;
  o.com_resolution = 25;
  o.com_samples = 1000;
  return o;
}

QualityMonteCarlo run_mc(const gp::GaussianProcess& g, const GraspEvaluation& ev, Eigen::Index n, std::uint64_t seed) {
  std::vector<DiscretisedLine> lines;
  for (const auto& l : ev.lines) lines.push_back(l.line);
  QualityMonteCarloOptions mo;
  mo.samples = n;
  mo.seed = seed;
  return monte_carlo_quality(g, lines, ev.com.grid, ev.spec.friction, mo);
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

std::string error_of(const std::string& json) {
  try {
    (void)parse_grasp_json(json, "g.json");
  } catch (const Error& e) {
    CHECK(e.category() == ErrorCategory::Input);
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("grasp file: round trip and errors name the file and the key", "[grasp_evaluation]") {
  const GraspSpec s = antipodal(0.2);
  const GraspSpec back = parse_grasp_json(grasp_to_json(s), "x");
  REQUIRE(back.lines.size() == 2);
  CHECK(back.lines[1].start.isApprox(s.lines[1].start));
  CHECK(back.friction == s.friction);
  CHECK(back.points_per_line == 31);
  const std::string ws = R"("workspace": {"lower": [0, 0], "upper": [10, 10]})";
  const std::string c2 = R"("contacts": [{"start": [0, 5], "direction": [1, 0]}, {"start": [10, 5], "direction": [-1, 0]}])";
  CHECK(error_of("{\"friction\": 0.5, " + ws + ", " + c2 + "}").empty());
  const std::string one = R"("contacts": [{"start": [0, 5], "direction": [1, 0]}])";
  CHECK(has(error_of("{\"friction\": 0.5, " + ws + ", " + one + "}"), "g.json: contacts: at least 2"));
  CHECK(has(error_of("{\"friction\": 0, " + ws + ", " + c2 + "}"), "g.json: friction"));
  CHECK(has(error_of("{\"friction\": -1, " + ws + ", " + c2 + "}"), "g.json: friction"));
  // NaN cannot be written in JSON; tools write null, which is rejected with the key.
  const std::string nan = R"("contacts": [{"start": [null, 5], "direction": [1, 0]}, {"start": [10, 5], "direction": [-1, 0]}])";
  CHECK(has(error_of("{\"friction\": 0.5, " + ws + ", " + nan + "}"), "g.json: contacts[0].start"));
  const std::string outside = R"("contacts": [{"start": [-1, 5], "direction": [1, 0]}, {"start": [10, 5], "direction": [-1, 0]}])";
  CHECK(has(error_of("{\"friction\": 0.5, " + ws + ", " + outside + "}"), "contacts[0].start: lies outside"));
  CHECK(has(error_of("{\"friction\": 0.5, " + c2 + "}"), "g.json: workspace"));
  CHECK(has(error_of("not json"), "g.json: not valid JSON"));
  CHECK_THROWS_AS(read_grasp_file("/nonexistent/grasp.json"), Error);
}

TEST_CASE("grasp file: a parallel jaw gives two finger lines, bad jaws name the field", "[grasp_evaluation][jaw]") {
  const std::string ws = R"("workspace": {"lower": [0, 0, 0], "upper": [1, 1, 1]})";
  const std::string jaw = R"("jaw": {"center": [0.5, 0.4, 0.5], "axis": [0, 2, 0], "width": 0.6, "approach": 0.3})";
  const GraspSpec s = parse_grasp_json("{\"friction\": 0.5, \"patch_radius\": 0.03, " + ws + ", " + jaw + "}", "j.json");
  REQUIRE(s.jaw);
  REQUIRE(s.lines.size() == 2);
  // Fingers at center -+ (w/2) u closing along +-u.
  CHECK((s.lines[0].start - Eigen::Vector3d(0.5, 0.1, 0.5)).norm() < 1e-12);
  CHECK((s.lines[0].direction - Eigen::Vector3d(0, 1, 0)).norm() < 1e-12);
  CHECK((s.lines[1].start - Eigen::Vector3d(0.5, 0.7, 0.5)).norm() < 1e-12);
  CHECK((s.lines[1].direction - Eigen::Vector3d(0, -1, 0)).norm() < 1e-12);
  CHECK(s.torsion == Approx(2.0 / 3.0 * 0.5 * 0.03).epsilon(1e-14));  // gamma = (2/3) tau a
  CHECK(s.jaw->approach == 0.3);
  // Round trip keeps the jaw form.
  const GraspSpec back = parse_grasp_json(grasp_to_json(s), "x");
  REQUIRE(back.jaw);
  CHECK(back.torsion == s.torsion);
  CHECK((back.lines[1].start - s.lines[1].start).norm() < 1e-15);
  // A finger beyond the workspace starts on its boundary (1e-9 of the reach inside).
  const GraspSpec wide = parse_grasp_json(
      "{\"friction\": 0.5, " + ws + R"(, "jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 5}})", "w.json");
  CHECK(wide.lines[0].start[0] == Approx(0.0).margin(1e-9));
  CHECK(wide.lines[1].start[0] == Approx(1.0).margin(1e-9));
  CHECK(wide.torsion == 0.0);  // point contacts unless torsion or patch_radius is given

  auto error = [](const std::string& text, ErrorCategory category) {
    try {
      (void)parse_grasp_json(text, "g.json");
    } catch (const Error& e) {
      CHECK(e.category() == category);
      CHECK(std::string(e.what()).find('\n') == std::string::npos);
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string head = "{\"friction\": 0.5, " + ws + ", ";
  CHECK(has(error(head + R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0}})", ErrorCategory::Usage),
            "g.json: jaw.width"));
  CHECK(has(error(head + R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": -1}})", ErrorCategory::Usage),
            "g.json: jaw.width"));
  CHECK(has(error(head + R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [0, 0, 0], "width": 0.5}})", ErrorCategory::Usage),
            "g.json: jaw.axis"));
  CHECK(has(error(head + R"("torsion": -0.1, "jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0.5}})",
                  ErrorCategory::Usage),
            "g.json: torsion"));
  CHECK(has(error(head + R"("patch_radius": -0.1, "jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0.5}})",
                  ErrorCategory::Usage),
            "g.json: patch_radius"));
  CHECK(has(error(head + R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0.5},
      "contacts": [{"start": [0, 0.5, 0.5], "direction": [1, 0, 0]}, {"start": [1, 0.5, 0.5], "direction": [-1, 0, 0]}]})",
                  ErrorCategory::Input),
            "g.json: jaw: a grasp is either point contacts"));
  CHECK(has(error(head + R"("jaw": {"center": [2, 0.5, 0.5], "axis": [1, 0, 0], "width": 0.5}})", ErrorCategory::Input),
            "g.json: jaw.center"));
  CHECK(has(error(head + R"("jaw": {"axis": [1, 0, 0], "width": 0.5}})", ErrorCategory::Input), "g.json: jaw.center: missing"));
  // A jaw or soft fingers in 2-D.
  CHECK(has(error(R"({"friction": 0.5, "workspace": {"lower": [0, 0], "upper": [1, 1]}, "jaw": {"center": [0.5, 0.5], "axis": [1, 0], "width": 0.5}})",
                  ErrorCategory::Input),
            "g.json: jaw"));
  CHECK(has(error(R"({"friction": 0.5, "torsion": 0.1, "workspace": {"lower": [0, 0], "upper": [1, 1]},
      "contacts": [{"start": [0, 0.5], "direction": [1, 0]}, {"start": [1, 0.5], "direction": [-1, 0]}]})",
                  ErrorCategory::Input),
            "g.json: torsion"));
}

TEST_CASE("evaluation of an antipodal grasp on a disc: eq. 14, Q(ḡ), b, b_loc", "[grasp_evaluation]") {
  const auto g = fit_shape(false, false);
  const auto ev = evaluate_grasp(g, antipodal(0.0), fast_options());
  REQUIRE(ev.expected_valid);
  // The fully observed disc: contacts at x = -1.5 and 1.5 (to within one line step 0.2 and the
  // GP's fit), inward normals (1, 0) / (-1, 0), z̄ at the centre by symmetry (to a grid cell).
  CHECK(std::abs(ev.expected.contacts[0].x() + 1.5) < 0.2);
  CHECK(std::abs(ev.expected.contacts[1].x() - 1.5) < 0.2);
  CHECK(ev.expected.normals[0].x() > 0.99);
  CHECK(ev.expected.normals[1].x() < -0.99);
  CHECK(ev.com.mean.norm() < 0.25);
  CHECK_FALSE(ev.com.outside_likely);
  // Q(ḡ) = the exact antipodal quality of the same grasp (independent call).
  CHECK(ev.expected_quality == Approx(ferrari_canny(ev.expected).quality));
  CHECK(ev.lipschitz.expected_quality.force_closure);
  CHECK(ev.lower_quality == Approx(ev.expected_quality - ev.lipschitz.bound));
  // The derived form carries (1 + tau) on the contact term too: never below eq. 22.
  CHECK(ev.lipschitz.bound >= ev.lipschitz_paper.bound);
  REQUIRE(ev.local.available);
  CHECK(ev.local.bound >= 0.0);
  CHECK(std::isfinite(ev.local.bound));
}

TEST_CASE("Monte Carlo quality: deterministic per seed, Theorem 3 per sample, b_loc at its confidence", "[grasp_evaluation]") {
  const auto g = fit_shape(false, true);  // the far side is unobserved
  const auto ev = evaluate_grasp(g, antipodal(0.3), fast_options());
  REQUIRE(ev.expected_valid);
  const Eigen::Index N = 1000;
  const auto mc = run_mc(g, ev, N, 7);
  const auto again = run_mc(g, ev, N, 7);
  CHECK(mc.quality == again.quality);
  CHECK(run_mc(g, ev, 50, 8).quality != mc.quality.head(50));
  CHECK(std::isfinite(mc.mean));
  CHECK(std::isfinite(mc.variance));
  long counted = 0;
  for (auto c : mc.histogram_counts) counted += c;
  CHECK(counted == N);

  // Theorem 3 per sample (derived form, s = 1): |q(g) − q(ḡ)| <= max_i (1 + tau)(|Δn_i|(1 + |r̄_i|)
  // + |Δr_i|), with r = c − z. Exact inequality: no tolerance beyond round-off.
  const double tau = ev.spec.friction;
  double mean_gap = 0.0, mean_sample_bound = 0.0;
  long contacts = 0;
  for (Eigen::Index s = 0; s < N; ++s) {
    if (mc.outcome[static_cast<std::size_t>(s)] != SampleOutcome::Contact) continue;
    double bound = 0.0;
    for (int i = 0; i < 2; ++i) {
      const Eigen::VectorXd rbar = ev.expected.contacts[static_cast<std::size_t>(i)] - ev.expected.center_of_mass;
      const Eigen::VectorXd r = mc.contacts[static_cast<std::size_t>(s)].col(i) - mc.com.col(s);
      const double dn = (mc.normals[static_cast<std::size_t>(s)].col(i) - ev.expected.normals[static_cast<std::size_t>(i)]).norm();
      bound = std::max(bound, (1 + tau) * (dn * (1 + rbar.norm()) + (r - rbar).norm()));
    }
    const double gap = std::abs(mc.quality[s] - ev.expected_quality);
    CHECK(gap <= bound + 1e-9);
    mean_gap += gap;
    mean_sample_bound += bound;
    ++contacts;
  }
  REQUIRE(contacts > N / 2);
  // So in expectation: |E[Q] − Q(ḡ)| <= E|ΔQ| <= E[max_i b_i(g)] (over the contact draws).
  CHECK(std::abs(mc.contact_mean - ev.expected_quality) <= mean_sample_bound / contacts + 1e-12);
  CHECK(mean_gap <= mean_sample_bound);
  // The Lipschitz b bounds the typical change (b is built from expected deviations, so it is a
  // bound on E|ΔQ| only up to E max_i vs max_i E; the measured margin is large).
  CHECK(mean_gap / contacts <= ev.lipschitz.bound);

  // b_loc at confidence 0.99: the violation fraction is binomial; allow 3 standard errors
  // of a 1 % rate over the contact draws: 0.01 + 3 sqrt(0.01 * 0.99 / n).
  REQUIRE(ev.local.available);
  const double violations = bound_violation_fraction(mc, ev.expected_quality, ev.local.bound);
  CHECK(violations <= 0.01 + 3 * std::sqrt(0.01 * 0.99 / static_cast<double>(contacts)));
  CHECK(ev.local.bound <= ev.lipschitz.bound);
}

TEST_CASE("degenerate grasps: misses, parallel normals, a centre of mass outside, bad friction", "[grasp_evaluation]") {
  const auto g = fit_shape(false, false);
  auto o = fast_options();
  o.com_samples = 200;
  SECTION("lines that miss the object: P(miss) reported, the miss counts as no grasp") {
    const auto ev = evaluate_grasp(g, antipodal(2.8), o);  // |y| = 2.8 > 1.5: passes above the disc
    CHECK_FALSE(ev.expected_valid);
    CHECK(ev.p_miss_max > 0.99);
    CHECK(ev.expected_quality == o.miss_quality);
    CHECK(ev.lower_quality == o.miss_quality);
    const auto mc = run_mc(g, ev, 200, 1);
    CHECK(mc.p_miss > 0.99);
    CHECK(mc.mean == Approx(o.miss_quality).margin(0.02));
    CHECK(std::isfinite(mc.variance));
  }
  SECTION("two lines from the same side: parallel normals, no force closure, finite") {
    GraspSpec s = antipodal(0.3);
    s.lines[1] = {Eigen::Vector2d(-3, -0.3), Eigen::Vector2d(1, 0)};
    const auto ev = evaluate_grasp(g, s, o);
    REQUIRE(ev.expected_valid);
    CHECK_FALSE(ev.lipschitz.expected_quality.force_closure);
    CHECK(ev.expected_quality <= 0.0);
    CHECK(std::isfinite(ev.lower_quality));
    CHECK(std::isfinite(ev.local.bound));
  }
  SECTION("an annulus: the centre of mass lies in the hole, flagged, results finite") {
    const auto ring = fit_shape(true, false);
    const auto ev = evaluate_grasp(ring, antipodal(0.0), o);
    CHECK(ev.com.outside_likely);
    CHECK(ev.com.mean.norm() < 0.3);
    REQUIRE(ev.expected_valid);
    CHECK(std::isfinite(ev.expected_quality));
  }
  SECTION("tau <= 0 and fewer than two lines are errors") {
    CHECK_THROWS_AS(evaluate_grasp(g, antipodal(0.0, 0.0), o), Error);
    GraspSpec one = antipodal(0.0);
    one.lines.pop_back();
    CHECK_THROWS_AS(evaluate_grasp(g, one, o), Error);
  }
}

TEST_CASE("set_candidate_points: 25 even points in 2-D and refined lines in 3-D unless given", "[grasp_evaluation]") {
  auto flat = antipodal_candidates(box(), Eigen::Vector2d(-1.5, -1.5), Eigen::Vector2d(1.5, 1.5), 3, 0.5, 3);
  const Workspace cube{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()};
  const ParallelJaw jaw{Eigen::Vector3d::Constant(0.5), Eigen::Vector3d::UnitX(), 0.5, 0.0};
  std::vector<GraspSpec> solid{parallel_jaw_grasp(cube, jaw, 0.5, 0.01), parallel_jaw_grasp(cube, jaw, 0.5, 0.01)};
  solid[1].points_per_line = 7;  // its own: kept
  for (const auto& c : flat) REQUIRE(c.points_per_line == 0);
  REQUIRE(solid[0].points_per_line == 0);
  auto flat_given = flat;
  auto solid_given = solid;
  set_candidate_points(flat, 0);
  set_candidate_points(solid, 0);
  for (const auto& c : flat) CHECK(c.points_per_line == kCandidatePoints2d);
  CHECK(solid[0].points_per_line == 0);
  CHECK(refines_lines(solid[0], EvaluationOptions{}));  // as gpis grasp
  CHECK(solid[1].points_per_line == 7);
  set_candidate_points(flat_given, 11);
  set_candidate_points(solid_given, 11);
  for (const auto& c : flat_given) CHECK(c.points_per_line == 11);
  CHECK(solid_given[0].points_per_line == 11);
  CHECK_FALSE(refines_lines(solid_given[0], EvaluationOptions{}));
  CHECK(solid_given[1].points_per_line == 7);
  CHECK_THROWS_WITH(set_candidate_points(flat, 1), Catch::Contains("expected 0 (the default) or at least 2, got 1"));
  CHECK_THROWS_AS(set_candidate_points(flat, -3), gpis::Error);
}

TEST_CASE("ranking: antipodal candidates, same order on 1 and 2 threads", "[grasp_evaluation]") {
  const auto g = fit_shape(false, true);
  const auto cands = antipodal_candidates(box(), Eigen::Vector2d(-1.5, -1.5), Eigen::Vector2d(1.5, 1.5), 12, 0.5, 3);
  REQUIRE(cands.size() == 12);
  for (const auto& c : cands) CHECK_NOTHROW(c.validate());
  RankOptions ro;
  ro.evaluation = fast_options();
  ro.evaluation.com_samples = 200;
  ro.evaluation.local_samples = 100;
  ro.threads = 1;
  const auto one = rank_candidates(g, cands, ro);
  ro.threads = 2;
  const auto two = rank_candidates(g, cands, ro);
  REQUIRE(one.size() == two.size());
  for (std::size_t i = 0; i < one.size(); ++i) {
    CHECK(one[i].index == two[i].index);
    CHECK(one[i].score == two[i].score);
    // Valid candidates (every line touches) first, those within max_miss before those that may
    // miss, each part by decreasing Q_l.
    if (i > 0) {
      const auto tier = [](const RankedCandidate& r) { return r.valid ? (r.may_miss ? 1 : 0) : 2; };
      CHECK((tier(one[i - 1]) < tier(one[i]) || (tier(one[i - 1]) == tier(one[i]) && one[i - 1].score >= one[i].score)));
    }
  }
  CHECK_THROWS_AS(parse_rank_criterion("best"), Error);
  // A cancel hook: true stops the workers with Cancelled (also with progress reports); false is no change.
  std::atomic<int> polls{0};
  ro.cancelled = [&polls] { return ++polls > 3; };
  CHECK_THROWS_AS(rank_candidates(g, cands, ro), gpis::Cancelled);
  polls = 0;
  ro.progress = [](long, long) {};
  CHECK_THROWS_AS(rank_candidates(g, cands, ro), gpis::Cancelled);
  ro.progress = nullptr;
  ro.cancelled = [] { return false; };
  const auto three = rank_candidates(g, cands, ro);
  for (std::size_t i = 0; i < one.size(); ++i) CHECK(three[i].score == one[i].score);
}

TEST_CASE("ranking by Q_l: candidates whose lines may miss follow those that touch within max_miss", "[grasp_evaluation]") {
  // The half-observed disc: lines through its unseen side may pass beside it. Q_l and b_loc hold
  // given contact, so unguarded a likely miss can outrank a sure contact.
  const auto g = fit_shape(false, true);
  const auto cands = antipodal_candidates(box(), Eigen::Vector2d(-1.5, -1.5), Eigen::Vector2d(1.5, 1.5), 40, 0.5, 7);
  RankOptions ro;
  ro.evaluation = fast_options();
  ro.evaluation.com_samples = 100;
  ro.evaluation.local_samples = 0;
  ro.max_miss = 1.0;  // the score alone
  const auto plain = rank_candidates(g, cands, ro);
  ro.max_miss = RankOptions{}.max_miss;
  const auto guarded = rank_candidates(g, cands, ro);
  REQUIRE(plain.size() == cands.size());
  REQUIRE(guarded.size() == cands.size());
  std::map<int, const RankedCandidate*> by_index;
  for (const auto& r : plain) {
    CHECK_FALSE(r.may_miss);
    by_index[r.index] = &r;
  }
  // The same evaluations; may_miss is the union bound of the lines' P(miss) above max_miss.
  int confident = 0, may_miss = 0;
  for (const auto& r : guarded) {
    const RankedCandidate& p = *by_index.at(r.index);
    CHECK(r.score == p.score);
    CHECK(r.p_miss_union == p.p_miss_union);
    CHECK(r.p_miss_union >= r.p_miss_max);
    CHECK(r.p_miss_union <= std::min(1.0, 2.0 * r.p_miss_max));
    CHECK(r.may_miss == (r.p_miss_union > 0.01));
    if (r.valid) (r.may_miss ? may_miss : confident) += 1;
  }
  REQUIRE(confident > 0);
  REQUIRE(may_miss > 0);
  // The guarded order is the plain one stably split: valid within max_miss, valid that may miss, invalid.
  std::vector<int> expected;
  for (int tier = 0; tier < 3; ++tier)
    for (const auto& r : plain) {
      const bool miss = r.p_miss_union > 0.01;
      if ((tier == 0 && r.valid && !miss) || (tier == 1 && r.valid && miss) || (tier == 2 && !r.valid)) expected.push_back(r.index);
    }
  for (std::size_t k = 0; k < guarded.size(); ++k) CHECK(guarded[k].index == expected[k]);
  // This case tells the two apart: unguarded, a likely miss outranks a sure contact.
  const auto first_miss = std::find_if(plain.begin(), plain.end(), [](const RankedCandidate& r) { return r.valid && r.p_miss_union > 0.01; });
  const auto last_sure = std::find_if(plain.rbegin(), plain.rend(), [](const RankedCandidate& r) { return r.valid && r.p_miss_union <= 0.01; });
  CHECK(first_miss - plain.begin() < plain.rend() - last_sure - 1);
  INFO("best candidate that may miss: P(miss) <= " << first_miss->p_miss_union);
  CHECK(first_miss->p_miss_union > 0.01);
  // By the Monte Carlo criteria the misses are in the score: no tier.
  ro.criterion = RankCriterion::ForceClosure;
  ro.monte_carlo.samples = 20;
  for (const auto& r : rank_candidates(g, cands, ro)) CHECK_FALSE(r.may_miss);
  ro.criterion = RankCriterion::LowerQuality;
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    ro.max_miss = bad;
    CHECK_THROWS_WITH(rank_candidates(g, cands, ro), "ranking: --max-miss must be in [0, 1]");
  }
}

TEST_CASE("ranking by Q_l with a screen: the best M at the screen's budget get the unscreened scores", "[grasp_evaluation]") {
  const auto g = fit_shape(false, true);
  const auto cands = antipodal_candidates(box(), Eigen::Vector2d(-1.5, -1.5), Eigen::Vector2d(1.5, 1.5), 24, 0.5, 5);
  RankOptions ro;
  ro.evaluation = ranking_evaluation_options(3);
  ro.threads = 1;
  const auto plain = rank_candidates(g, cands, ro);
  const auto plain_of = [&](int index) {
    return *std::find_if(plain.begin(), plain.end(), [&](const RankedCandidate& r) { return r.index == index; });
  };
  ro.screen = 24;  // all of them: no screen's pass, the same ranking
  CHECK_FALSE(runs_screen(ro, 24));
  const auto all = rank_candidates(g, cands, ro);
  REQUIRE(all.size() == plain.size());
  for (std::size_t k = 0; k < all.size(); ++k) {
    CHECK(all[k].index == plain[k].index);
    CHECK(all[k].score == plain[k].score);
    CHECK(all[k].valid == plain[k].valid);
    CHECK_FALSE(all[k].screened_out);
    CHECK(all[k].screen_quality == 0.0);
  }
  ro.screen = 6;
  CHECK(runs_screen(ro, 24));
  const auto six = rank_candidates(g, cands, ro);
  ro.threads = 2;
  const auto six2 = rank_candidates(g, cands, ro);
  REQUIRE(six.size() == plain.size());
  for (std::size_t k = 0; k < six.size(); ++k) {
    CHECK(six[k].index == six2[k].index);
    CHECK(six[k].score == six2[k].score);
    const RankedCandidate unscreened = plain_of(six[k].index);
    if (k < 6) {  // evaluated fully: the unscreened ranking's score, best first
      CHECK_FALSE(six[k].screened_out);
      CHECK(six[k].score == unscreened.score);
      CHECK(six[k].valid == unscreened.valid);
      if (k > 0) CHECK(six[k - 1].score >= six[k].score);
    } else {  // the screen's evaluation and score
      CHECK(six[k].screened_out);
      CHECK_FALSE(six[k].valid);
      CHECK(six[k].score == six[k].screen_quality);
      CHECK(six[k].status.rfind("screened out (", 0) == 0);
    }
  }
  // The screen is a cheaper evaluation, not the same one: some fully evaluated candidate scored differently there.
  CHECK(std::any_of(six.begin(), six.begin() + 6, [](const RankedCandidate& r) { return r.valid && r.screen_quality != r.score; }));
  // Here the unscreened best three are among the screen's best six.
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(six[k].index == plain[k].index);
    CHECK(six[k].score == plain[k].score);
  }
  ro.criterion = RankCriterion::ExpectedQuality;
  CHECK_THROWS_WITH(rank_candidates(g, cands, ro), Catch::Contains("--screen applies to --by pfc, ql and qloc, not eq"));
  CHECK(default_screen(RankCriterion::LowerQuality, 2) == kDefaultQualityScreen);
  CHECK(default_screen(RankCriterion::LowerQuality, 3) == 0);
  CHECK(default_screen(RankCriterion::ForceClosure, 3) == kDefaultScreen);
  CHECK(default_screen(RankCriterion::ExpectedQuality, 2) == 0);
  CHECK(default_rank_criterion(2) == RankCriterion::LowerQuality);
  CHECK(default_rank_criterion(3) == RankCriterion::ForceClosure);
  for (const auto c : {RankCriterion::LowerQuality, RankCriterion::LocalLowerQuality, RankCriterion::ExpectedQuality,
                       RankCriterion::ForceClosure})
    CHECK(parse_rank_criterion(rank_criterion_name(c)) == c);
  CHECK_FALSE(parse_rank_criterion_or_auto("auto").has_value());
  CHECK(parse_rank_criterion_or_auto("pfc").value() == RankCriterion::ForceClosure);
  CHECK_THROWS_WITH(parse_rank_criterion_or_auto("best"), Catch::Contains("'best' is not one of ql") &&
                                                              Catch::EndsWith(", or auto (ql in 2-D, pfc in 3-D)"));
}

TEST_CASE("ranking: a candidate's numerical failure is recorded and ranked last, other errors stop it", "[grasp_evaluation]") {
  // The evaluator stands in for rank_candidate: candidates 3 and 5 fail numerically (as the
  // dumbbell jaw of docs/benchmarks.md session 20, whose gradient conditional was indefinite).
  RankOptions ro;
  ro.criterion = RankCriterion::ForceClosure;
  const auto evaluate = [](int i) {
    if (i == 3 || i == 5) throw numerical_error("the conditional covariance of candidate-like " + std::to_string(i));
    RankedCandidate r;
    r.index = i;
    r.valid = true;
    r.score = 0.01 * i;
    return r;
  };
  const auto first = [](int n) {
    std::vector<int> out(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) out[static_cast<std::size_t>(i)] = i;
    return out;
  };
  for (const int threads : {1, 2}) {
    ro.threads = threads;
    const auto ranked = detail::rank_candidates_with(first(8), ro, evaluate);
    REQUIRE(ranked.size() == 8);
    const std::array<int, 8> order{7, 6, 4, 2, 1, 0, 3, 5};  // by score, then the failed ones by index
    for (std::size_t k = 0; k < 8; ++k) CHECK(ranked[k].index == order[k]);
    for (std::size_t k = 0; k < 6; ++k) CHECK_FALSE(ranked[k].failed);
    for (std::size_t k = 6; k < 8; ++k) {
      CHECK(ranked[k].failed);
      CHECK(ranked[k].status == "failed");
      CHECK_FALSE(ranked[k].valid);
      CHECK(ranked[k].score == 0.0);
      CHECK(ranked[k].error == "the conditional covariance of candidate-like " + std::to_string(ranked[k].index));
    }
    // A usage error (or any non-numerical one) stops the ranking and names the lowest failing candidate.
    CHECK_THROWS_WITH(detail::rank_candidates_with(first(8), ro, [&](int i) {
                        if (i >= 2) throw usage_error("bad thing " + std::to_string(i));
                        return evaluate(i);
                      }),
                      "candidate 2: bad thing 2");
    // Every candidate failing is an error (the first one's message).
    try {
      (void)detail::rank_candidates_with(first(3), ro, [](int) -> RankedCandidate { throw numerical_error("singular"); });
      FAIL("expected an error");
    } catch (const Error& e) {
      CHECK(e.category() == ErrorCategory::Numerical);
      CHECK(std::string(e.what()) == "ranking: every candidate failed; candidate 0: singular");
    }
    // The indices are the candidates' positions: a subset's errors and entries name them.
    CHECK_THROWS_WITH(detail::rank_candidates_with({4, 9}, ro, [](int i) -> RankedCandidate { throw usage_error("no " + std::to_string(i)); }),
                      "candidate 4: no 4");
    const auto subset = detail::rank_candidates_with({5, 9, 2}, ro, evaluate);
    REQUIRE(subset.size() == 3);
    CHECK(subset[0].index == 9);
    CHECK(subset[1].index == 2);
    CHECK(subset[2].index == 5);
    CHECK(subset[2].failed);
  }
}

namespace {
// `count` candidates from the antipodal sampler on an uncertain sphere (see the test below), soft
// fingers, and the light ranking settings the 3-D ranking tests share (by P(FC), one thread).
std::vector<GraspSpec> sphere_jaw_candidates(const gpis::gp::GaussianProcess& g, int count) {
  AntipodalOptions ao;
  ao.count = count;
  ao.max_width = 3.0;
  ao.friction = 0.5;
  ao.torsion = 0.02;
  ao.seed = 4;
  return antipodal_jaw_candidates(g, solidgp::cube(), solidgp::sphere_points(1.0, 300), ao).candidates;
}
RankOptions jaw_ranking_options() {
  RankOptions ro;
  ro.criterion = RankCriterion::ForceClosure;
  ro.evaluation = ranking_evaluation_options(7);
  ro.evaluation.com_resolution = 5;
  ro.evaluation.points_per_line = 13;
  ro.monte_carlo.samples = 50;
  ro.monte_carlo.seed = 7;
  ro.threads = 1;
  return ro;
}
}  // namespace

TEST_CASE("ranking in 3-D: jaw candidates by P(force closure), per-candidate brute force, threads",
          "[grasp_evaluation][jaw]") {
  // A sphere of radius 1 on a 7^3 grid (length 0.8, noise variance 0.01: small and uncertain,
  // for speed and for P(FC) < 1): candidates from the antipodal sampler, soft fingers (a pair
  // of point contacts is never in force closure).
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  const auto cands = sphere_jaw_candidates(g, 20);
  REQUIRE(cands.size() == 20);
  RankOptions ro = jaw_ranking_options();
  const auto one = rank_candidates(g, cands, ro);
  ro.threads = 2;
  const auto two = rank_candidates(g, cands, ro);
  REQUIRE(one.size() == 20);
  REQUIRE(two.size() == 20);
  for (std::size_t i = 0; i < one.size(); ++i) {
    CHECK(one[i].index == two[i].index);
    CHECK(one[i].score == two[i].score);
  }
  // Brute force: each candidate alone (its own evaluation, then its Monte Carlo with the lines'
  // gradients at their normal supports), on the shapes its seeds give (evaluation and Monte Carlo
  // seed + i, as rank_candidates documents), then sorted by P(FC), ties by index.
  const CenterOfMass com = expected_center_of_mass(g, cands.front().workspace, ro.evaluation);
  std::vector<std::pair<double, int>> alone;
  for (int i = 0; i < 20; ++i) {
    const auto& spec = cands[static_cast<std::size_t>(i)];
    EvaluationOptions eo = ro.evaluation;
    eo.seed += static_cast<std::uint64_t>(i);
    eo.keep_lines_joint = true;  // as rank_candidates by P(FC)
    const auto ev = evaluate_grasp(g, spec, eo, &com);
    QualityMonteCarloOptions mo = ro.monte_carlo;
    mo.seed += static_cast<std::uint64_t>(i);
    mo.center_of_mass = com.mean;  // as rank_candidates by P(FC): the lines' joint alone
    const auto mc = monte_carlo_quality(g, ev, spec.friction, mo);
    alone.emplace_back(mc.p_force_closure, i);
  }
  std::stable_sort(alone.begin(), alone.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  for (std::size_t i = 0; i < alone.size(); ++i) {
    INFO("rank " << i);
    CHECK(one[i].index == alone[i].second);
    CHECK(one[i].score == alone[i].first);
  }
  // The scores differ (the order is not just the index order of ties), and the best antipodal
  // jaw is in force closure on most shapes.
  INFO("P(FC): best " << one.front().score << ", worst " << one.back().score);
  CHECK(one.front().score > one.back().score);
  CHECK(one.front().score > 0.8);
  // The soft-finger model reached the Monte Carlo: with gamma = 0 no shape is in force closure.
  const GraspSpec& best = cands[static_cast<std::size_t>(one.front().index)];
  std::vector<DiscretisedLine> lines;
  for (const auto& l : best.lines) lines.push_back(discretise_by_count(best.workspace, l, 13));
  QualityMonteCarloOptions point = ro.monte_carlo;
  point.torsion = 0.0;
  CHECK(monte_carlo_quality(g, lines, com.grid, best.friction, point).p_force_closure == 0.0);
}

TEST_CASE("screen: P(force closure) at the mean's crossings, against rejection sampling of the joint", "[grasp_evaluation][jaw]") {
  // The uncertain sphere above; a jaw along x through (0, 0.2, 0): the mean crosses near x = -+0.98.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  ParallelJaw jaw;
  jaw.center = Eigen::Vector3d(0.0, 0.2, 0.0);
  jaw.axis = Eigen::Vector3d(1.0, 0.0, 0.0);
  jaw.width = 3.0;
  const GraspSpec spec = parallel_jaw_grasp(solidgp::cube(), jaw, 0.5, 0.02);
  const Eigen::VectorXd com = Eigen::Vector3d(0.0, 0.0, 0.0);
  const auto sc = screen_force_closure(g, spec, com, 4000, 11);
  REQUIRE(sc.crossed);
  // The contacts are on their lines and on the mean surface (to the cast's interpolation).
  const Eigen::VectorXd mu = g.predict_mean(sc.contacts);
  for (int i = 0; i < 2; ++i) {
    CHECK(std::abs(mu[i]) < 0.02);
    const Eigen::Vector3d off = sc.contacts.col(i) - spec.lines[static_cast<std::size_t>(i)].start;
    CHECK(off.normalized().dot(spec.lines[static_cast<std::size_t>(i)].direction.normalized()) > 1.0 - 1e-12);
  }
  CHECK(sc.p_force_closure > 0.05);
  CHECK(sc.p_force_closure < 0.95);
  // Independent route: draws of the UNconditional joint of (f, grad f) at the two contacts, kept
  // where |f| < 0.03 at both (conditioning on f = 0 by rejection), the fraction in force closure.
  const auto joint = g.predict_joint(sc.contacts, Eigen::Index{0});
  const Eigen::MatrixXd L = jittered_cholesky(joint.cov);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  long kept = 0, closed = 0;
  Grasp grasp;
  grasp.dim = 3;
  grasp.friction = spec.friction;
  grasp.torsion = spec.torsion;
  grasp.center_of_mass = com;
  grasp.contacts = {sc.contacts.col(0), sc.contacts.col(1)};
  grasp.normals.resize(2);
  Eigen::VectorXd z(8);
  for (long s = 0; s < 3000000 && kept < 20000; ++s) {
    for (int r = 0; r < 8; ++r) z[r] = normal(rng);
    const Eigen::VectorXd x = joint.mean + L * z;
    if (std::abs(x[0]) >= 0.03 || std::abs(x[1]) >= 0.03) continue;
    ++kept;
    for (int i = 0; i < 2; ++i) grasp.normals[static_cast<std::size_t>(i)] = -x.segment(2 + 3 * i, 3).normalized();
    closed += ferrari_canny(grasp).force_closure;
  }
  REQUIRE(kept >= 5000);
  const double brute = static_cast<double>(closed) / static_cast<double>(kept);
  // Binomial standard errors of both estimates (4000 screen draws, `kept` rejection draws).
  const double se = std::sqrt(brute * (1 - brute) / static_cast<double>(kept) + brute * (1 - brute) / 4000.0);
  INFO("screen " << sc.p_force_closure << ", rejection " << brute << " of " << kept << ", se " << se);
  CHECK(std::abs(sc.p_force_closure - brute) < 4.0 * se);
  // Deterministic for a seed; a jaw whose lines miss the mean surface screens to 0.
  CHECK(screen_force_closure(g, spec, com, 4000, 11).p_force_closure == sc.p_force_closure);
  ParallelJaw far = jaw;
  far.center = Eigen::Vector3d(0.0, 1.8, 1.8);
  const auto missed = screen_force_closure(g, parallel_jaw_grasp(solidgp::cube(), far, 0.5, 0.02), com, 100, 1);
  CHECK_FALSE(missed.crossed);
  CHECK(missed.p_force_closure == 0.0);
  CHECK_THROWS_AS(screen_force_closure(g, spec, com, 0, 1), Error);
  // Batched: the same contacts and scores as one call each (the missing jaw among them).
  std::vector<GraspSpec> specs;
  std::vector<std::uint64_t> seeds;
  for (int k = 0; k < 6; ++k) {
    ParallelJaw j = k == 3 ? far : jaw;
    j.center.y() += 0.05 * (k % 3);
    j.axis = Eigen::Vector3d(1.0, 0.1 * k, 0.0).normalized();
    specs.push_back(parallel_jaw_grasp(solidgp::cube(), j, 0.5, 0.02));
    seeds.push_back(20 + static_cast<std::uint64_t>(k));
  }
  const auto batch = screen_force_closure(g, specs, com, 2000, seeds);
  REQUIRE(batch.size() == specs.size());
  for (std::size_t k = 0; k < specs.size(); ++k) {
    INFO("grasp " << k);
    const auto one = screen_force_closure(g, specs[k], com, 2000, seeds[k]);
    CHECK(batch[k].crossed == one.crossed);
    CHECK(batch[k].crossed == (k != 3));
    CHECK(batch[k].p_force_closure == one.p_force_closure);
    if (one.crossed) CHECK(batch[k].contacts == one.contacts);
  }
  CHECK_THROWS_AS(screen_force_closure(g, specs, com, 2000, std::vector<std::uint64_t>{1}), Error);
}

TEST_CASE("ranking with a screen: the best M by the screen are evaluated fully, the rest follow", "[grasp_evaluation][jaw]") {
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  const auto cands = sphere_jaw_candidates(g, 12);
  REQUIRE(cands.size() == 12);
  RankOptions ro = jaw_ranking_options();
  const auto plain = rank_candidates(g, cands, ro);
  ro.screen = 12;  // all of them: the same ranking, with the screen's scores
  const auto all = rank_candidates(g, cands, ro);
  REQUIRE(all.size() == 12);
  for (std::size_t k = 0; k < 12; ++k) {
    CHECK(all[k].index == plain[k].index);
    CHECK(all[k].score == plain[k].score);
    CHECK_FALSE(all[k].screened_out);
    CHECK(all[k].screen_p_force_closure >= 0.0);
    CHECK(plain[k].screen_p_force_closure == -1.0);
  }
  ro.screen = 4;
  const auto four = rank_candidates(g, cands, ro);
  ro.threads = 2;
  const auto four2 = rank_candidates(g, cands, ro);
  REQUIRE(four.size() == 12);
  REQUIRE(four2.size() == 12);
  // By the screen's score (ties by index), as `all` recorded them.
  std::vector<std::pair<double, int>> by_screen;
  for (const auto& r : all) by_screen.emplace_back(r.screen_p_force_closure, r.index);
  std::stable_sort(by_screen.begin(), by_screen.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  std::vector<int> chosen;
  for (int k = 0; k < 4; ++k) chosen.push_back(by_screen[static_cast<std::size_t>(k)].second);
  for (std::size_t k = 0; k < 12; ++k) {
    CHECK(four[k].index == four2[k].index);
    CHECK(four[k].score == four2[k].score);
    const bool full = k < 4;
    CHECK(four[k].screened_out == !full);
    if (full) {
      CHECK(std::count(chosen.begin(), chosen.end(), four[k].index) == 1);
      // Its score is the full evaluation's, as without a screen.
      const auto same = std::find_if(plain.begin(), plain.end(), [&](const RankedCandidate& r) { return r.index == four[k].index; });
      CHECK(four[k].score == same->score);
      if (k > 0) CHECK(four[k - 1].score >= four[k].score);
    } else {
      CHECK(four[k].index == by_screen[k].second);
      CHECK(four[k].status.rfind("screened out", 0) == 0);
      CHECK(four[k].score == 0.0);
    }
  }
  ro.criterion = RankCriterion::ExpectedQuality;
  CHECK_THROWS_WITH(rank_candidates(g, cands, ro), Catch::Contains("--screen applies to --by pfc, ql and qloc, not eq"));
}

TEST_CASE("Monte Carlo quality: force closure does not depend on the centre of mass",
          "[grasp_evaluation][jaw]") {
  // The uncertain sphere and a soft-finger jaw slightly off-centre: some shapes hold, some do not.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  ParallelJaw jaw;
  jaw.center = Eigen::Vector3d(0.0, 0.3, 0.1);
  jaw.axis = Eigen::Vector3d(1.0, 0.2, 0.0);
  jaw.width = 4.0;
  const GraspSpec spec = parallel_jaw_grasp(solidgp::cube(), jaw, 0.5, 0.02);
  EvaluationOptions eo;
  eo.com_resolution = 8;
  const auto ev = evaluate_grasp(g, spec, eo);
  QualityMonteCarloOptions mo;
  mo.samples = 2000;
  mo.seed = 5;
  const auto sampled = monte_carlo_quality(g, ev, spec.friction, mo);
  // Draw by draw: each shape's grasp is in force closure at its own centre of mass exactly when
  // it is at the expected one, and at a point far from both.
  long checked = 0;
  for (Eigen::Index s = 0; s < sampled.samples; ++s) {
    if (sampled.outcome[static_cast<std::size_t>(s)] != SampleOutcome::Contact) continue;
    Grasp gr;
    gr.dim = 3;
    gr.friction = spec.friction;
    gr.torsion = spec.torsion;
    for (int i = 0; i < 2; ++i) {
      gr.contacts.push_back(sampled.contacts[static_cast<std::size_t>(s)].col(i));
      gr.normals.push_back(sampled.normals[static_cast<std::size_t>(s)].col(i));
    }
    const bool own = sampled.quality[s] > 0.0;
    gr.center_of_mass = ev.com.mean;
    CHECK(ferrari_canny(gr).force_closure == own);
    gr.center_of_mass = Eigen::Vector3d(0.7, -0.4, 0.5);
    CHECK(ferrari_canny(gr).force_closure == own);
    ++checked;
  }
  REQUIRE(checked > 1500);
  // So P(FC) over the lines' joint alone, at the expected centre of mass, estimates the same
  // probability: within 4 standard errors of the difference of two independent estimates.
  mo.center_of_mass = ev.com.mean;
  const auto fixed = monte_carlo_quality(g, ev, spec.friction, mo);
  CHECK(fixed.joint_size < sampled.joint_size);
  CHECK(fixed.p_no_object == 0.0);
  const double p = 0.5 * (sampled.p_force_closure + fixed.p_force_closure);
  INFO("P(FC) " << sampled.p_force_closure << " (grid) vs " << fixed.p_force_closure << " (fixed)");
  CHECK(p > 0.05);
  CHECK(p < 0.95);
  CHECK(std::abs(sampled.p_force_closure - fixed.p_force_closure) <= 4.0 * std::sqrt(2.0 * p * (1.0 - p) / 2000.0));
  mo.center_of_mass = Eigen::Vector2d::Zero();
  CHECK_THROWS_AS(monte_carlo_quality(g, ev, spec.friction, mo), gpis::Error);
}

TEST_CASE("b_loc at a ranking's normal budget: the filled bins stay out of its quantiles, its confidence holds",
          "[grasp_evaluation]") {
  // One round of 8 x 32 lattice points (ranking_evaluation_options) leaves bins unreached, each
  // with a share of 5.8 / 512 / 3 = 0.0038 in all: more than the tail of a normal block (0.01 / 5),
  // so with them in the quantiles the normals' interval had spanned the circle.
  const auto g = fit_shape(false, true);
  EvaluationOptions eo = fast_options();
  eo.normal_pass.shifts = 8;
  eo.normal_pass.points_per_shift = 32;
  eo.normal_pass.tv_tolerance = 0.0;
  const auto ev = evaluate_grasp(g, antipodal(0.3), eo);
  REQUIRE(ev.expected_valid);
  REQUIRE(ev.local.available);
  int filled = 0;
  std::vector<LineEvaluation> unfilled = ev.lines;  // the same normals, the fill taken out
  for (LineEvaluation& e : unfilled) {
    filled += e.normal_pass.filled_bins;
    REQUIRE(e.normals.filled.size() == static_cast<std::size_t>(e.normals.probability.size()));
    e.normals.probability = e.normals.resolved_probability();
    e.normals.filled.clear();
  }
  REQUIRE(filled > 0);
  const LocalBound same = local_bound(ev.expected, unfilled, ev.com, eo);
  CHECK(same.bound == ev.local.bound);
  CHECK(same.angle_low == ev.local.angle_low);
  CHECK(same.angle_high == ev.local.angle_high);
  for (std::size_t i = 0; i < 2; ++i) CHECK(ev.local.angle_high[i] - ev.local.angle_low[i] < 3.14159265358979323846);
  const Eigen::Index N = 1000;
  const auto mc = run_mc(g, ev, N, 7);
  long contacts = 0;
  for (auto o : mc.outcome) contacts += o == SampleOutcome::Contact ? 1 : 0;
  REQUIRE(contacts > N / 2);
  const double violations = bound_violation_fraction(mc, ev.expected_quality, ev.local.bound);
  INFO("b_loc " << ev.local.bound << ", violations " << violations << " of " << contacts);
  CHECK(violations <= 0.01 + 3 * std::sqrt(0.01 * 0.99 / static_cast<double>(contacts)));
}

TEST_CASE("b_loc in 3-D: a parallel jaw on an uncertain sphere, Monte Carlo violations at its confidence",
          "[grasp_evaluation][jaw]") {
  // The sphere of radius 1 on a 7^3 grid with noise variance 0.01 (uncertain), one jaw along x
  // through the centre with soft fingers.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  ParallelJaw jaw;
  jaw.center = Eigen::Vector3d::Zero();
  jaw.axis = Eigen::Vector3d::UnitX();
  jaw.width = 4.0;
  const GraspSpec spec = parallel_jaw_grasp(solidgp::cube(), jaw, 0.5, 0.02);
  EvaluationOptions eo;
  eo.com_resolution = 8;
  const auto ev = evaluate_grasp(g, spec, eo);
  REQUIRE(ev.expected_valid);
  REQUIRE(ev.local.available);
  CHECK(ev.local.gradient.size() == 9);  // (t, alpha, beta) per contact and z
  CHECK(ev.local.bound >= ev.local.sampled);
  CHECK(ev.local.bound >= ev.local.linearised);
  for (int i = 0; i < 2; ++i) {
    CHECK(ev.local.t_low[static_cast<std::size_t>(i)] <= ev.local.t_mean[static_cast<std::size_t>(i)]);
    CHECK(ev.local.t_high[static_cast<std::size_t>(i)] >= ev.local.t_mean[static_cast<std::size_t>(i)]);
    CHECK(ev.local.angle_high[static_cast<std::size_t>(i)] > 0.0);
    CHECK(ev.local.angle_low[static_cast<std::size_t>(i)] == -ev.local.angle_high[static_cast<std::size_t>(i)]);
  }
  CHECK(ev.local.com_radius > 0.0);
  QualityMonteCarloOptions mo;
  mo.samples = 600;
  mo.seed = 11;
  const auto mc = monte_carlo_quality(g, ev, spec.friction, mo);
  long contacts = 0;
  for (auto o : mc.outcome) contacts += o == SampleOutcome::Contact ? 1 : 0;
  REQUIRE(contacts > 300);
  // As in 2-D: at confidence 0.99 the violation fraction is binomial; 3 standard errors of 1 %.
  const double violations = bound_violation_fraction(mc, ev.expected_quality, ev.local.bound);
  INFO("b_loc " << ev.local.bound << ", b " << ev.lipschitz.bound << ", violations " << violations << " of "
                << contacts);
  CHECK(violations <= 0.01 + 3 * std::sqrt(0.01 * 0.99 / static_cast<double>(contacts)));
  CHECK(ev.local.bound <= ev.lipschitz.bound);
}

TEST_CASE("normal support: the smallest weights go while they hold at most the stated share", "[grasp_evaluation]") {
  Eigen::VectorXd w(6);
  w << 0.5, 0.0, 1e-14, 0.3, 2e-13, 0.2;  // sum 1 + 2.1e-13
  double dropped = -1.0;
  const auto kept = normal_support(w, 1e-12, &dropped);
  CHECK(kept == std::vector<Eigen::Index>{0, 3, 5});
  CHECK(dropped == Approx(2.1e-13).epsilon(1e-12));
  CHECK(normal_support(w, 0.0, &dropped) == std::vector<Eigen::Index>{0, 2, 3, 4, 5});  // only the exact 0
  CHECK(dropped == 0.0);
  CHECK_THROWS_AS(normal_support(w, 1.0), Error);
}

namespace {
// E[n] at the first crossing of brute-force joint samples on the line's points (f and grad f),
// and each component's standard error (sd / sqrt(contacts)).
struct SampledMeanNormal {
  Eigen::VectorXd mean, std_error;
};
SampledMeanNormal sampled_mean_normal(const gpis::gp::GaussianProcess& g, const Eigen::MatrixXd& points, Eigen::Index N) {
  MonteCarloOptions mo;
  mo.samples = N;
  mo.seed = 11;
  mo.normals = true;
  const auto mc = monte_carlo_first_contact(g.predict_joint(points, true), mo);
  const Eigen::Index dim = points.rows();
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(dim), sq = Eigen::VectorXd::Zero(dim);
  long n = 0;
  for (Eigen::Index c = 0; c < mc.normals.cols(); ++c) {
    if (mc.normals.col(c).squaredNorm() == 0.0) continue;
    sum += mc.normals.col(c);
    sq += mc.normals.col(c).cwiseAbs2();
    ++n;
  }
  REQUIRE(n > N / 20);
  SampledMeanNormal out;
  out.mean = sum / static_cast<double>(n);
  out.std_error = ((sq / static_cast<double>(n) - out.mean.cwiseAbs2()) / static_cast<double>(n)).cwiseSqrt();
  return out;
}
}  // namespace

TEST_CASE("line evaluation: 2-D normals at the first crossing agree with Monte Carlo, eq. 13 on request", "[grasp_evaluation]") {
  // The half-observed disc from above (its far side uncertain) and a near-tangent line: E[n] of the
  // first-crossing normals against the mean normal of brute-force joint samples at their first
  // crossing (the line's own points, f and grad f), within 4 combined standard errors: the samples'
  // (each component's sd / sqrt(N)) and the pass's (its bins' standard errors summed: |n_i| <= 1).
  const auto g = fit_shape(false, true);
  const EvaluationOptions eo = fast_options();
  for (const LineOfAction& line : {LineOfAction{Eigen::Vector2d(0.3, 3.0), Eigen::Vector2d(0.0, -1.0)},
                                  LineOfAction{Eigen::Vector2d(-3.0, 1.2), Eigen::Vector2d(1.0, 0.0)}}) {
    const auto e = evaluate_line(g, box(), line, 61, eo, false);
    REQUIRE_FALSE(e.missed);
    REQUIRE(e.normal_model == NormalModel::FirstCrossing);
    REQUIRE_FALSE(e.normal_fallback());
    REQUIRE(e.normal_pass.ran);
    CHECK(e.normal_pass.integration == "gradient noise");
    // The prefix up to the last point with contact mass, and what lies past it.
    REQUIRE(e.normal_support.front() == 0);
    CHECK(e.normal_support.back() == e.normal_points - 1);
    CHECK(e.normal_weight_left_out <= kNormalWeightLeftOut * e.contact.probability.sum());
    const SampledMeanNormal mc = sampled_mean_normal(g, e.line.points, 400000);
    const Eigen::VectorXd& mean_mc = mc.mean;
    const Eigen::VectorXd& se_mc = mc.std_error;
    const Eigen::Vector2d mean = e.normals.bin_mean.rowwise().sum();
    FirstContactNormals pass =
        conditional_first_contact_normals(g.predict_joint(e.line.points(Eigen::all, e.normal_support), true),
                                          [&] { DirectionBins b = eo.bins; b.dim = 2; return b; }(), eo.normal_pass);
    CHECK((pass.normals.probability - e.normals.probability).cwiseAbs().maxCoeff() == 0.0);  // the same pass
    const double se_pass = pass.normal_std_error.sum();
    for (int i = 0; i < 2; ++i) {
      INFO("line from (" << line.start.transpose() << "), component " << i << ": first crossing " << mean(i)
                         << ", Monte Carlo " << mean_mc(i) << " (se " << se_mc(i) << "), pass se " << se_pass);
      CHECK(std::abs(mean(i) - mean_mc(i)) <= 4.0 * std::hypot(se_mc(i), se_pass));
    }
    // Eq. 13 given f_k = 0 when asked: the mixture over the contact distribution at the points
    // with contact mass.
    EvaluationOptions eq13 = eo;
    eq13.normal_model_2d = NormalModel::OnZeroValue;
    const auto m = evaluate_line(g, box(), line, 61, eq13, false);
    REQUIRE(m.normal_model == NormalModel::OnZeroValue);
    CHECK_FALSE(m.normal_pass.ran);
    DirectionBins bins = eo.bins;
    bins.dim = 2;
    const auto direct = marginal_normal_distribution(g.predict_joint(m.line.points(Eigen::all, m.normal_support), true),
                                                     m.contact.probability(m.normal_support), bins);
    CHECK((direct.probability - m.normals.probability).cwiseAbs().maxCoeff() <= 1e-12);
    // On the line across the uncertain far side eq. 13 misses the same tolerance (E[n] (0.20, -0.59)
    // against Monte Carlo's (0.57, -0.52)): why the first crossing is the default.
    if (line.direction.x() != 0.0) {
      const Eigen::Vector2d mean13 = m.normals.bin_mean.rowwise().sum();
      INFO("eq. 13 " << mean13.transpose() << ", Monte Carlo " << mean_mc.transpose());
      CHECK((mean13 - mean_mc).cwiseAbs().maxCoeff() > 4.0 * std::hypot(se_mc.maxCoeff(), se_pass));
    }
  }
}

TEST_CASE("line evaluation: 3-D normals at the first crossing agree with Monte Carlo, eq. 13 on request",
          "[grasp_evaluation][jaw]") {
  // The uncertain sphere (7^3 noisy samples) and refined jaw lines 0.3 and 0.5 off its centre (the
  // normals spread): E[n] of the first-crossing normals (the gradient's noise by strata) against
  // brute-force joint samples, within 4 combined standard errors, as in 2-D.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  const Workspace w = solidgp::cube();
  EvaluationOptions eo;
  for (const double y : {0.3, 0.5}) {
    const LineOfAction line{Eigen::Vector3d(w.lower.x(), y, 0.1), Eigen::Vector3d::UnitX()};
    const auto e = evaluate_line(g, w, line, 60, eo, true);
    REQUIRE_FALSE(e.missed);
    REQUIRE(e.normal_model == NormalModel::FirstCrossing);
    REQUIRE_FALSE(e.normal_fallback());
    CHECK(e.normal_pass.integration == "gradient noise");
    REQUIRE(e.normal_support.front() == 0);
    CHECK(e.normal_support.back() == e.normal_points - 1);
    const SampledMeanNormal mc = sampled_mean_normal(g, e.line.points, 400000);
    const Eigen::Vector3d mean = e.normals.bin_mean.rowwise().sum();
    DirectionBins bins = eo.bins;
    bins.dim = 3;
    const FirstContactNormals pass = conditional_first_contact_normals(
        g.predict_joint(e.line.points(Eigen::all, e.normal_support), true), bins, eo.normal_pass);
    CHECK((pass.normals.probability - e.normals.probability).cwiseAbs().maxCoeff() == 0.0);  // the same pass
    const double se_pass = pass.normal_std_error.sum();
    for (int i = 0; i < 3; ++i) {
      INFO("line at y = " << y << ", component " << i << ": first crossing " << mean(i) << ", Monte Carlo "
                          << mc.mean(i) << " (se " << mc.std_error(i) << "), pass se " << se_pass);
      CHECK(std::abs(mean(i) - mc.mean(i)) <= 4.0 * std::hypot(mc.std_error(i), se_pass));
    }
    // Eq. 13 given f_k = 0 when asked.
    EvaluationOptions eq13 = eo;
    eq13.normal_model_3d = NormalModel::OnZeroValue;
    const auto m = evaluate_line(g, w, line, 60, eq13, true);
    REQUIRE(m.normal_model == NormalModel::OnZeroValue);
    CHECK_FALSE(m.normal_pass.ran);
    const auto direct = marginal_normal_distribution(g.predict_joint(m.line.points(Eigen::all, m.normal_support), true),
                                                     m.contact.probability(m.normal_support), bins);
    CHECK((direct.probability - m.normals.probability).cwiseAbs().maxCoeff() <= 1e-12);
  }
}

TEST_CASE("line evaluation: a first-crossing pass that reaches no contact falls back to eq. 13 and says so",
          "[grasp_evaluation]") {
  // A budget of 2 x 1 lattice points (4 evaluations) on a line that passes 0.1 above the observed
  // disc: its contact mass is resolved by the contact pass but reached by none of the 4.
  const auto g = fit_shape(false, false);
  EvaluationOptions eo = fast_options();
  eo.normal_pass.shifts = 2;
  eo.normal_pass.points_per_shift = 1;
  eo.normal_pass.tv_tolerance = 0.0;
  const auto e = evaluate_line(g, box(), {Eigen::Vector2d(-3.0, 1.6), Eigen::Vector2d(1.0, 0.0)}, 31, eo, false);
  INFO("P(miss) " << e.contact.p_miss);
  REQUIRE_FALSE(e.missed);
  CHECK(e.normal_fallback());
  CHECK(e.normal_model == NormalModel::OnZeroValue);
  CHECK(e.normal_pass.ran);
  CHECK(e.normals.probability.sum() == Approx(1.0));
}

TEST_CASE("line evaluation: normals from the points with contact mass equal the full joint's", "[grasp_evaluation][jaw]") {
  // A refined 3-D line (the default) on the uncertain sphere: the points past the object carry
  // (almost) no contact mass, so eq. 13 from their gradients' joint is eq. 13 from the whole
  // line's, up to the mass left out, delta (normal_weight_left_out, and the bins the estimator
  // did not reach, which hold only a share of a bound): a mixture of total weight W loses at most
  // 2 delta / (W - delta) in any bin, its mean resultant vector moves by as much, the mean
  // direction by that over the resultant length R, and E|n - n_bar| by both.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  const Workspace w = solidgp::cube();
  const LineOfAction line{Eigen::Vector3d(w.lower.x(), 0.1, 0.0), Eigen::Vector3d::UnitX()};
  EvaluationOptions eo;
  eo.normal_model_3d = NormalModel::OnZeroValue;
  const auto e = evaluate_line(g, w, line, 60, eo, true);
  REQUIRE_FALSE(e.missed);
  INFO(e.line.size() << " points, normals from " << e.normal_points);
  CHECK(e.normal_points < e.line.size());
  CHECK(e.normal_weight_left_out <= kNormalWeightLeftOut * e.contact.probability.sum());
  DirectionBins bins = eo.bins;
  bins.dim = 3;
  const auto full = marginal_normal_distribution(g.predict_joint(e.line.points, true), e.contact.probability, bins);
  REQUIRE(full.probability.size() == e.normals.probability.size());
  double delta = e.normal_weight_left_out;
  for (Eigen::Index k = 0; k < e.contact.probability.size(); ++k)
    if (e.contact.unreached[static_cast<std::size_t>(k)]) delta += e.contact.probability(k);
  const double W = e.contact.probability.sum(), shift = 2.0 * delta / (W - delta) + 1e-12;
  INFO("mass left out " << delta << " of " << W);
  CHECK(delta <= 2e-6 * W);
  CHECK((full.probability - e.normals.probability).cwiseAbs().maxCoeff() <= shift);
  const auto p = normal_parameters(full);
  const double direction = shift / (p.mean_resultant_length - shift);
  CHECK((p.mean_direction - e.normal_parameters.mean_direction).norm() <= direction);
  CHECK(std::abs(p.expected_deviation - e.normal_parameters.expected_deviation) <= 2.0 * shift + direction);
}

namespace {
// One soft-finger jaw along x, 0.3 off the uncertain sphere's centre (the contacts' normals spread),
// and options of 25 points per line and a 5^3 centre-of-mass grid.
GraspSpec off_centre_jaw() {
  ParallelJaw jaw;
  jaw.center = Eigen::Vector3d(0.0, 0.3, 0.0);
  jaw.axis = Eigen::Vector3d::UnitX();
  jaw.width = 4.0;
  return parallel_jaw_grasp(solidgp::cube(), jaw, 0.5, 0.02);
}
EvaluationOptions coarse_jaw_options() {
  EvaluationOptions eo;
  eo.com_resolution = 5;
  eo.points_per_line = 25;
  return eo;
}
}  // namespace

TEST_CASE("conditional_root: round-off below zero is clipped and counted, a real negative eigenvalue is an error",
          "[grasp_evaluation]") {
  Eigen::Matrix3d A;
  A << 0.3, -0.1, 0.2, 0.05, 0.4, -0.3, 0.1, 0.2, 0.25;
  const Eigen::Matrix3d pd = A * A.transpose() + 0.01 * Eigen::Matrix3d::Identity();
  int clipped = -1;
  Eigen::MatrixXd R = conditional_root(pd, pd.diagonal().maxCoeff(), "test", &clipped);
  CHECK(clipped == 0);
  CHECK((R * R.transpose() - pd).cwiseAbs().maxCoeff() <= 1e-15);
  // Nearly determined: rank one, and round-off of 1e-12 below it (reference 1).
  const Eigen::Vector3d v(0.6, -0.8, 0.2);
  const Eigen::Matrix3d near = v * v.transpose() - 1e-12 * Eigen::Matrix3d::Identity();
  REQUIRE(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(near).eigenvalues()[0] < 0.0);  // Cholesky would fail
  R = conditional_root(near, 1.0, "test", &clipped);
  CHECK(clipped == 2);
  CHECK((R * R.transpose() - v * v.transpose()).cwiseAbs().maxCoeff() <= 2e-12);
  // The gradient conditional that stopped `gpis grasp` (the box seen by 4 cameras, a tilted jaw):
  // eigenvalues -3.2e-9, 1.1e-5, 1.1e-5 against a prior variance of 0.033.
  Eigen::Matrix3d seen;
  seen << 1.046638069748286e-05, 2.3180950559779142e-06, 2.5300239633543496e-07, 2.3180950559779142e-06,
      6.4510882069601649e-07, -1.1548748964695715e-06, 2.5300239633543496e-07, -1.1548748964695715e-06,
      1.0859278263436814e-05;
  REQUIRE(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(seen).eigenvalues()[0] == Approx(-3.206e-9).epsilon(1e-3));
  CHECK_THROWS(jittered_cholesky(seen));  // what the Monte Carlo did before
  R = conditional_root(seen, 0.033008445419847432, "test", &clipped);
  CHECK(clipped == 1);
  CHECK((R * R.transpose() - seen).cwiseAbs().maxCoeff() <= 3.3e-9);
  // An eigenvalue of -1e-5 against a variance of 1 is not round-off.
  const Eigen::Matrix3d indefinite = v * v.transpose() - 1e-5 * Eigen::Matrix3d::Identity();
  CHECK_THROWS_WITH(conditional_root(indefinite, 1.0, "the gradient given a draw"),
                    Catch::StartsWith("the gradient given a draw: the conditional covariance has an eigenvalue"));
  CHECK_THROWS_AS(conditional_root(Eigen::MatrixXd::Zero(2, 3), 1.0, "test"), gpis::Error);
}

TEST_CASE("jittered_cholesky: a joint too ill-conditioned for the conditionals gets the jitter that bounds it",
          "[grasp_evaluation]") {
  // Positive definite but with eigenvalues 1, 0.5 and 1e-13 (condition 1e13): Cholesky succeeds
  // without jitter, yet W = C L^-T from it loses every digit (the dumbbell jaw of session 21).
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix3d cov = Q * Eigen::Vector3d(1.0, 0.5, 1e-13).asDiagonal() * Q.transpose();
  REQUIRE(Eigen::LLT<Eigen::Matrix3d>(cov).info() == Eigen::Success);
  double jitter = -1.0;
  const Eigen::MatrixXd L = jittered_cholesky(cov, &jitter);
  CHECK(jitter > 0.0);
  CHECK((L * L.transpose() - cov - jitter * Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-14);
  const Eigen::VectorXd d = L.diagonal();
  CHECK(std::pow(d.maxCoeff() / d.minCoeff(), 2) <= kMaxJointCondition);
  // The smallest step of the ladder (scale x 10^k) that does it: a tenth of it would not.
  Eigen::Matrix3d less = cov;
  less.diagonal().array() += jitter / 10.0;
  const Eigen::VectorXd dl = Eigen::LLT<Eigen::Matrix3d>(less).matrixLLT().diagonal();
  CHECK(std::pow(dl.maxCoeff() / dl.minCoeff(), 2) > kMaxJointCondition);
  // A well-conditioned joint gets none.
  const Eigen::Matrix3d fine = Q * Eigen::Vector3d(1.0, 0.5, 0.1).asDiagonal() * Q.transpose();
  (void)jittered_cholesky(fine, &jitter);
  CHECK(jitter == 0.0);
}

TEST_CASE("Monte Carlo quality: gradients at some points only and the rest from the conditional have the same law",
          "[grasp_evaluation][jaw]") {
  // The uncertain sphere and one jaw: P(FC) and the mean contact normal over 4000 shapes with the
  // gradients at every line point, at the normal supports (the default of the evaluation overload),
  // and at the single most likely point per line (most contacts then take the conditional
  // gradient). The three agree to within 4 combined standard errors.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  const GraspSpec spec = off_centre_jaw();
  EvaluationOptions eo = coarse_jaw_options();
  const auto ev = evaluate_grasp(g, spec, eo);
  REQUIRE(ev.expected_valid);
  QualityMonteCarloOptions mo;
  mo.samples = 4000;
  mo.seed = 3;
  mo.torsion = spec.torsion;
  mo.center_of_mass = ev.com.mean;
  std::vector<DiscretisedLine> lines;
  std::vector<std::vector<Eigen::Index>> top;
  for (const auto& l : ev.lines) {
    lines.push_back(l.line);
    Eigen::Index k = 0;
    l.contact.probability.maxCoeff(&k);
    top.push_back({k});
    CHECK(l.normal_points < l.line.size());
  }
  const auto all = monte_carlo_quality(g, lines, ev.com.grid, spec.friction, mo);
  const auto support = monte_carlo_quality(g, ev, spec.friction, mo);
  mo.gradient_points = top;
  const auto single = monte_carlo_quality(g, lines, ev.com.grid, spec.friction, mo);
  CHECK(all.gradients_conditioned == 0);
  CHECK(support.gradients_conditioned == 0);  // the supports hold all but 1e-12 of the mass
  CHECK(single.gradients_conditioned > 1000);
  CHECK(support.joint_size < all.joint_size);
  const auto mean_normal = [](const QualityMonteCarlo& mc, int line) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t s = 0; s < mc.normals.size(); ++s)
      if (mc.outcome[s] == SampleOutcome::Contact) sum += mc.normals[s].col(line);
    return Eigen::Vector3d(sum / static_cast<double>(mc.normals.size()));
  };
  for (const auto* other : {&support, &single}) {
    const double p = all.p_force_closure, q = other->p_force_closure;
    const double se = std::sqrt(p * (1 - p) / 4000.0 + q * (1 - q) / 4000.0);
    INFO("P(FC) all " << p << ", other " << q << ", conditioned " << other->gradients_conditioned);
    CHECK(std::abs(p - q) <= 4 * se + 1e-12);
    for (int line = 0; line < 2; ++line)  // each normal's coordinate has variance <= 1 per draw
      CHECK((mean_normal(all, line) - mean_normal(*other, line)).cwiseAbs().maxCoeff() <= 4 * std::sqrt(2.0 / 4000.0));
  }
}

TEST_CASE("grasp evaluation: the kept lines' joint gives the normals and the Monte Carlo of a fresh prediction",
          "[grasp_evaluation][jaw]") {
  // keep_lines_joint predicts the lines' joint once (f everywhere, grad f at the normal supports):
  // the normals from its blocks equal the per-line ones, and the Monte Carlo with a fixed centre
  // of mass that reuses it draws the shapes a new prediction of the same joint gives.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  const GraspSpec spec = off_centre_jaw();
  EvaluationOptions eo = coarse_jaw_options();
  const auto each = evaluate_grasp(g, spec, eo);
  eo.keep_lines_joint = true;
  const auto kept = evaluate_grasp(g, spec, eo);
  REQUIRE(each.expected_valid);
  REQUIRE(kept.expected_valid);
  CHECK_FALSE(each.lines_joint);
  REQUIRE(kept.lines_joint);
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK((each.lines[i].normals.probability - kept.lines[i].normals.probability).cwiseAbs().maxCoeff() <= 1e-12);
    CHECK((each.lines[i].normal_parameters.mean_direction - kept.lines[i].normal_parameters.mean_direction).norm() <= 1e-12);
  }
  CHECK(std::abs(each.expected_quality - kept.expected_quality) <= 1e-12);
  QualityMonteCarloOptions mo;
  mo.samples = 2000;
  mo.seed = 5;
  mo.center_of_mass = kept.com.mean;
  const auto reused = monte_carlo_quality(g, kept, spec.friction, mo);
  const auto fresh = monte_carlo_quality(g, each, spec.friction, mo);
  CHECK(reused.joint_size == kept.lines_joint->mean.size());
  CHECK(reused.joint_size == fresh.joint_size);
  long same = 0;
  for (std::size_t s = 0; s < reused.outcome.size(); ++s)
    same += reused.outcome[s] == fresh.outcome[s] && (reused.normals[s] - fresh.normals[s]).cwiseAbs().maxCoeff() <= 1e-9;
  CHECK(same == 2000);
  CHECK(reused.p_force_closure == fresh.p_force_closure);
  CHECK(reused.p_force_closure > 0.0);
  CHECK(reused.p_force_closure < 1.0);
}

TEST_CASE("grasp evaluation: the lines on one thread and on two give the same evaluation", "[grasp_evaluation][jaw]") {
  // Each line is evaluated on its own thread when there are two (EvaluationOptions::threads): on
  // the compact kernel with the sparse back end (its reach and supernodal solves run concurrently)
  // the contact distributions, normals, bounds and the kept joint equal the serial ones exactly.
  const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 9, 0.01, "wendland4", "sparse");
  const GraspSpec spec = off_centre_jaw();
  EvaluationOptions eo;
  eo.com_resolution = 6;
  eo.threads = 1;
  const auto serial = evaluate_grasp(g, spec, eo);
  eo.threads = 2;
  const auto both = evaluate_grasp(g, spec, eo);
  REQUIRE(serial.expected_valid);
  REQUIRE(both.expected_valid);
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(serial.lines[i].line.t == both.lines[i].line.t);
    CHECK(serial.lines[i].contact.probability == both.lines[i].contact.probability);
    CHECK(serial.lines[i].normals.probability == both.lines[i].normals.probability);
    CHECK(serial.lines[i].line.size() > 25);  // refined: the default 3-D lines
  }
  CHECK(serial.expected_quality == both.expected_quality);
  CHECK(serial.local.bound == both.local.bound);
  eo.keep_lines_joint = true;
  const auto kept = evaluate_grasp(g, spec, eo);
  eo.threads = 1;
  const auto kept_serial = evaluate_grasp(g, spec, eo);
  REQUIRE(kept.lines_joint);
  REQUIRE(kept_serial.lines_joint);
  CHECK(kept.lines_joint->cov == kept_serial.lines_joint->cov);
  eo.threads = -1;
  CHECK_THROWS_WITH(evaluate_grasp(g, spec, eo), Catch::Contains("grasp evaluation: threads"));
}
