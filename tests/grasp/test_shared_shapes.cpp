// Rankings by P(force closure) on shared posterior shapes (RankOptions::shared): the count equals
// a brute-force count of each candidate alone on the same shapes, the shared count has the law of
// the candidate's own draws, and the ranking does not depend on the thread count.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "gpis/grasp/antipodal_sampler.h"
#include "gpis/grasp/ferrari_canny.h"
#include "gpis/grasp/grasp_candidates.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/quality_monte_carlo.h"
#include "grasp/solid_gp.h"

using namespace gpis;
using namespace gpis::grasp;

namespace shared_shapes_test {

// The uncertain sphere of the 3-D ranking tests on the compact kernel (which can share shapes),
// soft-finger jaw candidates from the antipodal sampler.
const gp::GaussianProcess& sphere() {
  static const auto g = solidgp::fit_sdf(solidgp::sphere_sdf, 9, 0.01, "wendland4", "sparse");
  return g;
}
// The first `count` of the sampler's (it returns fewer than asked when draws miss the cone).
std::vector<GraspSpec> candidates(int count) {
  AntipodalOptions ao;
  ao.count = 2 * count;
  ao.max_width = 3.0;
  ao.friction = 0.5;
  ao.torsion = 0.02;
  ao.seed = 4;
  auto out = antipodal_jaw_candidates(sphere(), solidgp::cube(), solidgp::sphere_points(1.0, 300), ao).candidates;
  if (static_cast<int>(out.size()) > count) out.resize(static_cast<std::size_t>(count));
  return out;
}
RankOptions options() {
  RankOptions ro;
  ro.criterion = RankCriterion::ForceClosure;
  ro.evaluation = ranking_evaluation_options(7);
  ro.evaluation.com_resolution = 5;
  ro.monte_carlo.samples = 50;
  ro.monte_carlo.seed = 7;
  ro.shared = 20;
  ro.shared_samples = 300;
  ro.threads = 1;
  return ro;
}

}  // namespace shared_shapes_test

// [heavy]: ~100 s each under the sanitizers (scripts/sanitize.sh leaves them out); the third case
// runs the shared path there.
TEST_CASE("shared shapes: the ranking equals each candidate counted alone on the same shapes", "[shared_shapes][heavy]") {
  using namespace shared_shapes_test;
  const auto& g = sphere();
  const auto cands = candidates(20);
  REQUIRE(cands.size() == 20);
  RankOptions ro = options();
  RankSummary summary;
  const auto ranked = rank_candidates(g, cands, ro, summary);
  // As many of the 20 as fit kMaxSharedShapeEntries (their lines' entries), the best first.
  const int K = summary.shared;
  REQUIRE(K >= 10);
  INFO("shapes: " << summary.shape_entries << " entries, jitter " << summary.shapes.jitter);
  // The order of the candidates' own draws, which chooses the shared ones and their order in the shapes.
  ro.shared = 0;
  RankSummary none;
  const auto own = rank_candidates(g, cands, ro, none);
  CHECK(none.shared == 0);
  REQUIRE(own.size() == 20);
  const std::vector<RankedCandidate> chosen(own.begin(), own.begin() + K);
  // Brute force, written out here: each candidate's own evaluation (seeds + index), its lines up to
  // the end of their normal supports, the shapes' points in the documented order (every
  // candidate's value-only points, then its points with gradients, candidates in the own order).
  const CenterOfMass com = expected_center_of_mass(g, cands.front().workspace, ro.evaluation);
  struct Alone {
    std::vector<DiscretisedLine> lines;
    std::vector<std::vector<char>> has_gradient;
  };
  std::vector<Alone> alone(20);
  std::vector<Eigen::VectorXd> value_points, gradient_points;
  std::vector<std::vector<std::vector<Eigen::Index>>> row(20);  // [candidate][line][point]: value row; gradient rows after
  std::vector<std::vector<std::vector<Eigen::Index>>> gradient_at(20);
  for (const auto& r : chosen) {
    REQUIRE_FALSE(r.failed);
    const auto& spec = cands[static_cast<std::size_t>(r.index)];
    EvaluationOptions eo = ro.evaluation;
    eo.seed += static_cast<std::uint64_t>(r.index);
    eo.keep_lines_joint = true;
    const auto ev = evaluate_grasp(g, spec, eo, &com);
    Alone& a = alone[static_cast<std::size_t>(r.index)];
    for (const auto& l : ev.lines) {
      REQUIRE_FALSE(l.normal_support.empty());
      const Eigen::Index end = *std::max_element(l.normal_support.begin(), l.normal_support.end()) + 1;
      a.lines.push_back(line_prefix(l.line, end));
      std::vector<char> h(static_cast<std::size_t>(end), 0);
      for (const auto k : l.normal_support) h[static_cast<std::size_t>(k)] = 1;
      a.has_gradient.push_back(h);
    }
  }
  // Rows: value-only points first (candidate by candidate, line by line), then gradient points.
  Eigen::Index values = 0, gradients = 0;
  for (const auto& r : chosen)
    for (const auto& h : alone[static_cast<std::size_t>(r.index)].has_gradient)
      for (const char c : h) (c ? gradients : values) += 1;
  const Eigen::Index q = values + gradients;
  Eigen::MatrixXd Q(3, q);
  Eigen::Index next_value = 0, next_gradient = values;
  for (const auto& r : chosen) {
    const auto u = static_cast<std::size_t>(r.index);
    const Alone& a = alone[u];
    row[u].resize(a.lines.size());
    gradient_at[u].resize(a.lines.size());
    for (std::size_t i = 0; i < a.lines.size(); ++i)
      for (Eigen::Index k = 0; k < a.lines[i].size(); ++k) {
        const bool h = a.has_gradient[i][static_cast<std::size_t>(k)];
        const Eigen::Index at = h ? next_gradient++ : next_value++;
        Q.col(at) = a.lines[i].points.col(k);
        row[u][i].push_back(at);
        gradient_at[u][i].push_back(h ? q + (at - values) * 3 : -1);
      }
  }
  const auto shapes = g.sample_joint(Q, values, ro.shared_samples, ro.monte_carlo.seed);
  CHECK(summary.shape_entries == shapes.values.rows());
  std::vector<std::pair<double, int>> counted;
  for (const auto& r : chosen) {
    const auto u = static_cast<std::size_t>(r.index);
    const auto& spec = cands[u];
    long closures = 0;
    for (Eigen::Index s = 0; s < shapes.values.cols(); ++s) {
      Grasp grasp;
      grasp.dim = 3;
      grasp.friction = spec.friction;
      grasp.torsion = spec.torsion;
      grasp.center_of_mass = com.mean;
      bool touches = true;
      for (std::size_t i = 0; i < alone[u].lines.size() && touches; ++i) {
        Eigen::Index hit = -1;
        for (std::size_t k = 0; k < row[u][i].size() && hit < 0; ++k)
          if (shapes.values(row[u][i][k], s) <= 0.0) hit = static_cast<Eigen::Index>(k);
        if (hit < 0) {
          touches = false;
          break;
        }
        const Eigen::Index gr = gradient_at[u][i][static_cast<std::size_t>(hit)];
        REQUIRE(gr >= 0);  // inside the normal support
        const Eigen::Vector3d grad = shapes.values.block(gr, s, 3, 1);
        grasp.contacts.push_back(alone[u].lines[i].points.col(hit));
        grasp.normals.push_back(-grad.normalized());
      }
      if (touches && ferrari_canny(grasp, ro.monte_carlo.quality).force_closure) ++closures;
    }
    counted.emplace_back(static_cast<double>(closures) / static_cast<double>(shapes.values.cols()), r.index);
  }
  std::stable_sort(counted.begin(), counted.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  for (std::size_t i = 0; i < counted.size(); ++i) {
    INFO("rank " << i);
    CHECK(ranked[i].shared_shapes);
    CHECK(ranked[i].index == counted[i].second);
    CHECK(ranked[i].score == counted[i].first);
    CHECK(ranked[i].mc_p_force_closure == counted[i].first);
  }
  // Each shared entry keeps its own draws' count, which the unshared ranking reports; the others
  // follow in the unshared ranking's order.
  for (int i = 0; i < K; ++i) {
    const auto& r = ranked[static_cast<std::size_t>(i)];
    const auto it = std::find_if(own.begin(), own.end(), [&](const RankedCandidate& o) { return o.index == r.index; });
    CHECK(r.own_p_force_closure == it->mc_p_force_closure);
  }
  for (std::size_t i = static_cast<std::size_t>(K); i < ranked.size(); ++i) {
    CHECK_FALSE(ranked[i].shared_shapes);
    CHECK(ranked[i].index == own[i].index);
    CHECK(ranked[i].score == own[i].score);
  }
  CHECK(counted.front().first > counted.back().first);
}

TEST_CASE("shared shapes: each candidate's count has the law of its own draws", "[shared_shapes][heavy]") {
  using namespace shared_shapes_test;
  const auto& g = sphere();
  const auto cands = candidates(12);
  REQUIRE(cands.size() == 12);
  RankOptions ro = options();
  ro.monte_carlo.samples = 2000;
  ro.shared_samples = 2000;
  RankSummary summary;
  const auto ranked = rank_candidates(g, cands, ro, summary);
  INFO(summary.shapes_note << "; entries " << summary.shape_entries);
  REQUIRE(summary.shared == 12);
  // The shared count against the candidate's own 2000 draws from its whole lines' exact joint: two
  // independent binomial estimates of one P(force closure) (the shared lines end where all but
  // 1e-12 of the contact mass is), within 4.5 standard errors of their difference.
  int within = 0;
  for (const auto& r : ranked) {
    const double a = r.mc_p_force_closure, b = r.own_p_force_closure;
    const double se = std::sqrt((a * (1 - a) + b * (1 - b)) / 2000.0 + 1e-12);
    INFO("candidate " << r.index << ": shared " << a << ", own " << b);
    CHECK(std::abs(a - b) <= 4.5 * se);
    within += std::abs(a - b) <= 4.5 * se;
  }
  CHECK(within == 12);
}

TEST_CASE("shared shapes: the same ranking on one thread and on two", "[shared_shapes]") {
  using namespace shared_shapes_test;
  const auto& g = sphere();
  const auto cands = candidates(6);
  REQUIRE(cands.size() == 6);
  RankOptions ro = options();
  ro.monte_carlo.samples = 30;
  ro.shared_samples = 100;
  ro.threads = 2;
  RankSummary summary;
  const auto two = rank_candidates(g, cands, ro, summary);
  CHECK(summary.shared == 6);
  ro.threads = 1;
  const auto one = rank_candidates(g, cands, ro);
  REQUIRE(one.size() == two.size());
  for (std::size_t i = 0; i < one.size(); ++i) {
    CHECK(one[i].index == two[i].index);
    CHECK(one[i].score == two[i].score);
    CHECK(one[i].shared_shapes);
    CHECK(one[i].shared_shapes == two[i].shared_shapes);
  }
}

TEST_CASE("shared shapes: off, on a kernel without compact support, and bad settings", "[shared_shapes]") {
  using namespace shared_shapes_test;
  const auto se = solidgp::fit_sdf(solidgp::sphere_sdf, 7, 0.01);
  AntipodalOptions ao;
  ao.count = 4;
  ao.max_width = 3.0;
  ao.torsion = 0.02;
  ao.seed = 4;
  const auto cands = antipodal_jaw_candidates(se, solidgp::cube(), solidgp::sphere_points(1.0, 300), ao).candidates;
  RankOptions ro = options();
  RankSummary summary;
  const auto ranked = rank_candidates(se, cands, ro, summary);
  CHECK(summary.shared == 0);
  CHECK_THAT(summary.shapes_note, Catch::Contains("no compact support"));
  for (const auto& r : ranked) CHECK_FALSE(r.shared_shapes);
  ro.shared = -1;
  CHECK_THROWS_WITH(rank_candidates(se, cands, ro), Catch::Contains("--shared must be >= 0"));
  ro.shared = 3;
  ro.shared_samples = 0;
  CHECK_THROWS_WITH(rank_candidates(se, cands, ro), Catch::Contains("--shared-samples must be >= 1"));
}
