// Lines of action through a box workspace: exit point, discretisation, bad input.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <string>

#include "gpis/error.h"
#include "gpis/grasp/line_of_action.h"

using namespace gpis::grasp;

namespace {
Workspace box2() { return {Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(2.0, 1.0)}; }
Workspace box3() { return {Eigen::Vector3d(-1.0, -1.0, -1.0), Eigen::Vector3d(1.0, 1.0, 1.0)}; }
bool usage_error_mentions(const std::function<void()>& f, const std::string& word) {
  try {
    f();
  } catch (const gpis::Error& e) {
    return e.category() == gpis::ErrorCategory::Usage &&
           std::string(e.what()).find(word) != std::string::npos;
  }
  return false;
}
}  // namespace

TEST_CASE("exit point of a ray from inside a 2-D box", "[line]") {
  // From (0.5, 0.5) along (1, 1): y reaches 1 after 0.5 in y, i.e. arc length 0.5*sqrt(2).
  const LineOfAction line{Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(3.0, 3.0)};
  CHECK(exit_distance(box2(), line) == Approx(0.5 * std::sqrt(2.0)));
  const auto d = discretise_by_count(box2(), line, 11);
  REQUIRE(d.size() == 11);
  CHECK(d.b.isApprox(Eigen::Vector2d(1.0, 1.0)));
  CHECK(d.points.col(0).isApprox(line.start));
  CHECK(d.points.col(10).isApprox(d.b));
  CHECK(d.step == Approx(0.05 * std::sqrt(2.0)));
  for (Eigen::Index k = 1; k < 11; ++k)
    CHECK((d.points.col(k) - d.points.col(k - 1)).norm() == Approx(d.step));
  // Axis direction with a negative component.
  const LineOfAction left{Eigen::Vector2d(1.5, 0.2), Eigen::Vector2d(-2.0, 0.0)};
  CHECK(exit_distance(box2(), left) == Approx(1.5));
}

TEST_CASE("3-D line and discretisation by step", "[line]") {
  const LineOfAction line{Eigen::Vector3d(0.0, 0.0, -1.0), Eigen::Vector3d(0.0, 0.0, 1.0)};
  CHECK(exit_distance(box3(), line) == Approx(2.0));
  const auto d = discretise_by_step(box3(), line, 0.25);
  CHECK(d.size() == 9);  // 0, 0.25, ..., 2.0 (length a multiple of the step)
  CHECK(d.points.col(8).isApprox(Eigen::Vector3d(0.0, 0.0, 1.0)));
  const auto e = discretise_by_step(box3(), line, 0.3);
  CHECK(e.size() == 7);  // 0 .. 1.8
  CHECK(e.t(6) == Approx(1.8));
  // Start on the boundary pointing inwards is fine.
  const LineOfAction corner{Eigen::Vector3d(-1.0, -1.0, -1.0), Eigen::Vector3d(1.0, 1.0, 1.0)};
  CHECK(exit_distance(box3(), corner) == Approx(2.0 * std::sqrt(3.0)));
}

TEST_CASE("bad lines and parameters are usage errors naming the parameter", "[line]") {
  const Workspace R = box2();
  const LineOfAction good{Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(1.0, 0.0)};
  CHECK(usage_error_mentions(
      [&] { exit_distance(R, {Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d::Zero()}); },
      "direction"));
  CHECK(usage_error_mentions(
      [&] { exit_distance(R, {Eigen::Vector2d(3.0, 0.5), Eigen::Vector2d(1.0, 0.0)}); }, "start"));
  CHECK(usage_error_mentions(
      [&] { exit_distance(R, {Eigen::Vector2d(2.0, 0.5), Eigen::Vector2d(1.0, 0.0)}); },
      "zero length"));
  CHECK(usage_error_mentions([&] { discretise_by_count(R, good, 1); }, "T"));
  CHECK(usage_error_mentions([&] { discretise_by_count(R, good, 200000); }, "T"));
  CHECK(usage_error_mentions([&] { discretise_by_step(R, good, 0.0); }, "step"));
  CHECK(usage_error_mentions([&] { discretise_by_step(R, good, 10.0); }, "step"));
  CHECK(usage_error_mentions([&] { discretise_by_step(R, good, 1e-9); }, "step"));
  CHECK(usage_error_mentions(
      [&] { exit_distance(R, {Eigen::Vector3d(0.5, 0.5, 0.0), Eigen::Vector3d(1, 0, 0)}); },
      "start"));
  const Workspace bad{Eigen::Vector2d(1.0, 0.0), Eigen::Vector2d(0.0, 1.0)};
  CHECK(usage_error_mentions([&] { exit_distance(bad, good); }, "workspace"));
}

TEST_CASE("a line of action by its two end points: T points from a to b, both exact", "[line]") {
  const Eigen::Vector3d a(0.1, -0.2, 0.3), b(0.7, 0.4, -0.9);
  const DiscretisedLine line = discretise_segment(a, b, 7);
  REQUIRE(line.size() == 7);
  CHECK(line.points.col(0) == Eigen::VectorXd(a));
  CHECK(line.points.col(6) == Eigen::VectorXd(b));  // exactly b, no round-off
  CHECK(line.length == Approx((b - a).norm()).epsilon(1e-15));
  CHECK(line.step == Approx(line.length / 6).epsilon(1e-15));
  CHECK((line.unit - (b - a).normalized()).norm() < 1e-15);
  for (Eigen::Index k = 0; k < 7; ++k) {
    const Eigen::Vector3d expected = a + (b - a) * (static_cast<double>(k) / 6.0);
    CHECK((line.points.col(k) - expected).norm() < 1e-15);
    CHECK(line.t(k) == Approx(line.length * static_cast<double>(k) / 6.0).margin(1e-15));
  }
  // The same points as the workspace route when b is where the ray leaves the box.
  const Workspace R{Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(2.0, 1.0)};
  const DiscretisedLine boxed = discretise_by_count(R, {Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(1.0, 0.0)}, 11);
  const DiscretisedLine ends = discretise_segment(Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(2.0, 0.5), 11);
  CHECK((boxed.points - ends.points).cwiseAbs().maxCoeff() < 1e-15);

  CHECK(usage_error_mentions([&] { discretise_segment(a, a, 5); }, "coincide"));
  CHECK(usage_error_mentions([&] { discretise_segment(a, b, 1); }, "T"));
  CHECK(usage_error_mentions([&] { discretise_segment(a, Eigen::Vector2d(0, 0), 5); }, "sizes"));
  CHECK(usage_error_mentions([&] { discretise_segment(a, Eigen::Vector3d(NAN, 0, 0), 5); }, "not finite"));
}
