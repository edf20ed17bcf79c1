// The refined line discretisation (issue 16, part 4): windows where the contact can be, a step of
// at most min_step or a fraction of the posterior's spread, agreement with a uniformly fine line.
#include <catch2/catch.hpp>
#include <cmath>

#include "gpis/error.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/grasp_parameters.h"
#include "gpis/grasp/line_refinement.h"
#include "grasp/solid_gp.h"

using namespace gpis;
using namespace gpis::grasp;

namespace {

const gp::GaussianProcess& sphere_gp() {
  static const gp::GaussianProcess g = solidgp::fit_sdf(solidgp::sphere_sdf, 9);
  return g;
}

LineOfAction along_x(double y) { return {Eigen::Vector3d(-2.0, y, 0.0), Eigen::Vector3d::UnitX()}; }

// A noisier fit, so the contact is spread over several fine steps, and options with a 0.01 step.
const gp::GaussianProcess& noisy_sphere_gp() {
  static const gp::GaussianProcess g = solidgp::fit_sdf(solidgp::sphere_sdf, 9, 4e-3);
  return g;
}
LineRefinementOptions coarse_min_step() {
  LineRefinementOptions options;
  options.min_step = 0.01;
  return options;
}

}  // namespace

TEST_CASE("a refined line finds the sphere's surface to within 2e-3 of the extent, with its step bounded",
          "[line_refinement]") {
  const auto& g = sphere_gp();
  const Workspace w = solidgp::cube();
  LineRefinement info;
  const DiscretisedLine line = refined_line(g, w, along_x(0.0), 13, LineRefinementOptions{}, &info);
  REQUIRE(info.refined);
  REQUIRE(info.windows.size() == 1);
  // The window holds the crossing at t = 1 (x = -1), and the points lie on it, in order.
  CHECK(info.windows[0].first < 1.0);
  CHECK(info.windows[0].second > 1.0);
  for (Eigen::Index k = 1; k < line.size(); ++k) REQUIRE(line.t[k] > line.t[k - 1]);
  const auto joint = g.predict_joint(line.points, false);
  const ContactDistribution c = first_contact_distribution(joint);
  CHECK(c.p_miss < 1e-9);
  const auto params = contact_parameters(line.points, c.probability, c.p_miss);
  // The posterior mean's zero crossing on the line, by bisection: c̄ is within 2e-3 of the 4-wide
  // workspace of it (the 2 mm on a 1 m box), far below the even line's step of 1/3.
  double lo = -1.5, hi = -0.5;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (g.predict(Eigen::Vector3d(mid, 0.0, 0.0), false).mean[0] > 0.0 ? lo : hi) = mid;
  }
  const double crossing = 0.5 * (lo + hi);
  INFO("c̄ " << params.mean[0] << ", mean crossing " << crossing << ", fine step " << info.fine_step
            << ", E|c - c̄| " << params.expected_deviation);
  CHECK(std::abs(params.mean[0] - crossing) < 8e-3);
  // So c̄ is as close to the exact surface as the fit's surface is (9^3 nodes, spacing 0.5), plus that.
  CHECK(std::abs(params.mean[0] - (-1.0)) <= std::abs(crossing - (-1.0)) + 8e-3);

  // The step: at most min_step (1e-3 of the extent), or below the posterior's spread.
  const double min_step = 4e-3;
  CHECK(info.fine_step <= std::max(min_step * (1.0 + 1e-9), params.expected_deviation));
  // The even discretisation of the same T puts the contact on its grid (step 1/3).
  const DiscretisedLine even = discretise_by_count(w, along_x(0.0), 13);
  CHECK(even.step > 80.0 * info.fine_step);
  CHECK(info.excluded_bound < 1e-9);
}

TEST_CASE("a line beside the sphere misses: no window, the scan itself, P(miss) ~ 1", "[line_refinement]") {
  const auto& g = sphere_gp();
  LineRefinement info;
  const DiscretisedLine line = refined_line(g, solidgp::cube(), along_x(1.6), 13, LineRefinementOptions{}, &info);
  CHECK(info.refined);
  CHECK(info.windows.empty());
  CHECK(line.size() == info.scan_points);
  const ContactDistribution c = first_contact_distribution(g.predict_joint(line.points, false));
  CHECK(c.p_miss > 1.0 - 1e-9);
}

TEST_CASE("the refined line agrees with the uniformly fine one on its points to the standard error",
          "[line_refinement]") {
  const gp::GaussianProcess& g = noisy_sphere_gp();
  const Workspace w = solidgp::cube();
  const LineRefinementOptions options = coarse_min_step();
  LineRefinement info;
  const DiscretisedLine fine = refined_line(g, w, along_x(0.3), 13, options, &info);
  REQUIRE(info.windows.size() == 1);
  const DiscretisedLine uniform = discretise_by_step(w, along_x(0.3), info.fine_step);
  REQUIRE(uniform.size() > 3 * fine.size());
  ContactOptions co;  // the default estimator (conditional) on a fixed budget
  co.points_per_shift = 4096;
  co.tv_tolerance = 0.0;
  const ContactDistribution cf = first_contact_distribution(g.predict_joint(fine.points, false), co);
  const ContactDistribution cu = first_contact_distribution(g.predict_joint(uniform.points, false), co);
  // Every refined point is a point of the uniform line. A refined bin k holds the first crossings
  // in the gap since refined point k - 1: it is compared with the uniform line's bins in that gap
  // (one bin inside a fine window; a coarse kept point lumps its gap, as the refinement intends).
  Eigen::Index j = 0;
  double gap_sum = 0.0, gap_var = 0.0;
  for (Eigen::Index k = 0; k < fine.size(); ++k) {
    for (; j < uniform.size() && uniform.t[j] < fine.t[k] + 1e-9; ++j) {
      gap_sum += cu.probability[j];
      gap_var += cu.std_error[j] * cu.std_error[j];
    }
    REQUIRE(std::abs(uniform.t[j - 1] - fine.t[k]) < 1e-9);
    const double se = std::sqrt(cf.std_error[k] * cf.std_error[k] + gap_var);
    INFO("k = " << k << " refined " << cf.probability[k] << " uniform over its gap " << gap_sum << " +- " << se);
    CHECK(std::abs(cf.probability[k] - gap_sum) <= 4.0 * se + info.excluded_bound + 1e-12);
    gap_sum = gap_var = 0.0;
  }
  CHECK(std::abs(cf.p_miss - cu.p_miss) <= 4.0 * std::hypot(cf.p_miss_std_error, cu.p_miss_std_error) +
                                               info.excluded_bound + 1e-12);
  CHECK(cf.p_miss < 1e-6);
}

TEST_CASE("points that can hold at most fine_mass stay on the line at the coarse step, on the fine grid",
          "[line_refinement]") {
  const gp::GaussianProcess& g = noisy_sphere_gp();
  const Workspace w = solidgp::cube();
  const LineRefinementOptions options = coarse_min_step();
  LineRefinement info, all_info;
  const DiscretisedLine line = refined_line(g, w, along_x(0.3), 13, options, &info);
  LineRefinementOptions all = options;
  all.fine_mass = all.mass_tolerance;  // every kept point refined
  const DiscretisedLine everywhere = refined_line(g, w, along_x(0.3), 13, all, &all_info);
  REQUIRE(!info.windows.empty());
  // The fine windows lie in the kept ones; the coarse step is the fine step times a power of two,
  // at most the scan's, so every point is on the grid k * fine_step.
  for (const auto& [t0, t1] : info.windows) {
    bool inside = false;
    for (const auto& [k0, k1] : info.kept_windows) inside = inside || (k0 <= t0 + 1e-12 && t1 <= k1 + 1e-12);
    CHECK(inside);
  }
  const double ratio = info.coarse_step / info.fine_step;
  CHECK(std::abs(std::exp2(std::round(std::log2(ratio))) - ratio) < 1e-9 * ratio);
  CHECK(info.coarse_step <= info.scan_step * (1.0 + 1e-9));
  for (Eigen::Index k = 0; k < line.size(); ++k) {
    const double m = line.t[k] / info.fine_step;
    CHECK(std::abs(m - std::round(m)) < 1e-6);
  }
  // Refined only where the mass can be: no larger than the uniformly fine line of its finest step
  // (refining every kept point can be coarser there: its one long window gets a longer step).
  CHECK(line.size() < discretise_by_step(w, along_x(0.3), info.fine_step).size());
  // The contact is where it was: c̄ within one fine step of the line refined everywhere.
  ContactOptions co;
  co.method = ContactMethod::LineOrder;
  co.points_per_shift = 4096;
  const ContactDistribution c = first_contact_distribution(g.predict_joint(line.points, false), co);
  const ContactDistribution ce = first_contact_distribution(g.predict_joint(everywhere.points, false), co);
  const auto p = contact_parameters(line.points, c.probability, c.p_miss);
  const auto pe = contact_parameters(everywhere.points, ce.probability, ce.p_miss);
  CHECK((p.mean - pe.mean).norm() <= info.fine_step);
  // fine_mass below mass_tolerance is refused, naming the field.
  all.fine_mass = 0.5 * all.mass_tolerance;
  CHECK_THROWS_WITH(refined_line(g, w, along_x(0.3), 13, all, nullptr), Catch::Contains("fine_mass must be in"));
}

TEST_CASE("evaluate_grasp refines in 3-D by default, not in 2-D, not with a fixed T, bad options name the field",
          "[line_refinement]") {
  GraspSpec spec;
  spec.workspace = solidgp::cube();
  spec.lines = {along_x(0.0), {Eigen::Vector3d(2.0, 0.0, 0.0), -Eigen::Vector3d::UnitX()}};
  EvaluationOptions eo;
  CHECK(refines_lines(spec, eo));
  eo.refinement.mode = LineRefinementOptions::Mode::Off;
  CHECK_FALSE(refines_lines(spec, eo));
  eo.refinement.mode = LineRefinementOptions::Mode::Auto;
  spec.points_per_line = 40;
  CHECK_FALSE(refines_lines(spec, eo));
  spec.points_per_line = 0;
  eo.points_per_line = 40;
  CHECK_FALSE(refines_lines(spec, eo));
  eo.points_per_line = 0;
  GraspSpec flat;
  flat.workspace.lower = Eigen::Vector2d(-2.0, -2.0);
  flat.workspace.upper = Eigen::Vector2d(2.0, 2.0);
  flat.lines = {{Eigen::Vector2d(-2.0, 0.0), Eigen::Vector2d::UnitX()}, {Eigen::Vector2d(2.0, 0.0), -Eigen::Vector2d::UnitX()}};
  CHECK_FALSE(refines_lines(flat, eo));
  eo.refinement.mode = LineRefinementOptions::Mode::On;
  CHECK(refines_lines(flat, eo));

  LineRefinementOptions bad;
  bad.mass_tolerance = -1.0;
  CHECK_THROWS_WITH(refined_line(sphere_gp(), solidgp::cube(), along_x(0.0), 13, bad),
                    Catch::Contains("mass_tolerance"));
  bad = {};
  bad.points_per_window = 0;
  CHECK_THROWS_WITH(refined_line(sphere_gp(), solidgp::cube(), along_x(0.0), 13, bad),
                    Catch::Contains("points_per_window"));
}
