// Expanding-polytope distance to a hull boundary, against closed forms and against Qhull.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>

#include "gpis/error.h"
#include "gpis/grasp/expanding_polytope.h"
#include "gpis/grasp/ferrari_canny.h"
#include "grasp/grasp_fixtures.h"

using gpis::grasp::expanding_polytope_min_offset;
using gpis::grasp::ferrari_canny;
using gpis::grasp::FerrariCannyOptions;
using gpis::grasp::Grasp;
using gpis::grasp::HullMethod;
using gpis::grasp::wrench_set_quality;

using grasp_fixtures::random_grasp;

TEST_CASE("Expanding polytope: cross-polytope and cube in 3..6 dimensions (closed forms)",
          "[grasp][expanding_polytope]") {
  for (int dim = 3; dim <= 6; ++dim) {
    INFO("dimension " << dim);
    // conv{±e_i}: every facet is sum x_i s_i = 1, at distance 1/sqrt(dim).
    Eigen::MatrixXd cross(dim, 2 * dim);
    cross << Eigen::MatrixXd::Identity(dim, dim), -Eigen::MatrixXd::Identity(dim, dim);
    const auto a = expanding_polytope_min_offset(cross);
    REQUIRE(a.has_value());
    CHECK_FALSE(a->origin_separated);
    CHECK(a->min_offset == Approx(1.0 / std::sqrt(dim)).epsilon(1e-12));
    CHECK(a->facets_final == (1 << dim));  // a simplicial polytope with 2^dim facets
    // The cube {±1}^dim, shifted by 0.25 e_1: facets x_i = ±1, nearest x_1 = -1 at 0.75.
    // Its facets are squares: the polytope is triangulated, coplanar points abound.
    Eigen::MatrixXd cube(dim, 1 << dim);
    for (int v = 0; v < (1 << dim); ++v)
      for (int i = 0; i < dim; ++i) cube(i, v) = ((v >> i) & 1) != 0 ? 1.0 : -1.0;
    cube.row(0).array() += 0.25;
    const auto b = expanding_polytope_min_offset(cube);
    REQUIRE(b.has_value());
    CHECK(b->min_offset == Approx(0.75).epsilon(1e-12));
  }
}

TEST_CASE("Expanding polytope equals Qhull on random point sets in 3..6 dimensions",
          "[grasp][expanding_polytope]") {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  int inside = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int dim = 3 + trial % 4;
    const int count = dim + 2 + trial % 40;  // still full-dimensional with one duplicate
    Eigen::MatrixXd points(dim, count);
    for (Eigen::Index k = 0; k < points.size(); ++k) points(k) = normal(rng);
    points.row(0).array() += 1.5 * normal(rng);  // the origin often outside
    if (trial % 5 == 0) points.col(count - 1) = points.col(0);  // a duplicate point
    INFO("trial " << trial << ", dimension " << dim << ", points " << count);
    const auto qhull = wrench_set_quality(points, HullMethod::Qhull);
    const auto expanded = expanding_polytope_min_offset(points);
    REQUIRE(expanded.has_value());
    if (qhull.force_closure) {
      ++inside;
      CHECK_FALSE(expanded->origin_separated);
      CHECK(expanded->min_offset == Approx(qhull.quality).epsilon(1e-10).margin(1e-12));
    } else {
      // Outside: either a separating normal was found or the smallest offset is <= 0.
      CHECK((expanded->origin_separated || expanded->min_offset <= 1e-12));
    }
    // Through the public entry point the answer is Qhull's, also outside (Wolfe distance).
    const auto automatic = wrench_set_quality(points, HullMethod::Expanding);
    CHECK(automatic.quality == Approx(qhull.quality).epsilon(1e-10).margin(1e-12));
    CHECK(automatic.force_closure == qhull.force_closure);
    CHECK(automatic.status == qhull.status);
  }
  CHECK(inside > 100);  // both branches exercised
  CHECK(inside < 300);
}

TEST_CASE("Expanding polytope certifies every random 3-D grasp in force closure and equals Qhull",
          "[grasp][expanding_polytope]") {
  // 4 contacts x l edges: each contact's l wrenches lie in a 3-D subspace of the 6-D wrench
  // space, so the hull has many coplanar points (why Qhull needs its merging).
  std::mt19937_64 rng(2024);
  FerrariCannyOptions qhull, automatic;
  qhull.hull_method = HullMethod::Qhull;
  int closure = 0;
  for (int edges : {4, 8, 16}) {
    qhull.cone_edges = automatic.cone_edges = edges;
    for (int trial = 0; trial < 150; ++trial) {
      const Grasp g = random_grasp(rng, 3, 3 + trial % 3, 0.5 + 0.5 * (trial % 2));
      INFO("edges " << edges << ", trial " << trial);
      const auto reference = ferrari_canny(g, qhull);
      const auto fast = ferrari_canny(g, automatic);
      CHECK(fast.quality == Approx(reference.quality).epsilon(1e-10).margin(1e-12));
      CHECK(fast.force_closure == reference.force_closure);
      CHECK(fast.status == reference.status);
      if (!reference.force_closure) continue;
      ++closure;
      // The search itself (no Qhull fallback) certified this polytope.
      const auto expanded = expanding_polytope_min_offset(gpis::grasp::primitive_wrenches(g, automatic));
      REQUIRE(expanded.has_value());
      CHECK(expanded->min_offset == Approx(reference.quality).epsilon(1e-10));
    }
  }
  CHECK(closure > 100);
}

TEST_CASE("Expanding polytope refuses what it cannot certify", "[grasp][expanding_polytope]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  SECTION("a flat set (all points in a hyperplane through the origin)") {
    Eigen::MatrixXd points(4, 20);
    for (Eigen::Index k = 0; k < points.size(); ++k) points(k) = normal(rng);
    points.row(3).setZero();
    CHECK_FALSE(expanding_polytope_min_offset(points).has_value());
    const auto q = wrench_set_quality(points, HullMethod::Expanding);
    CHECK(q.status == "degenerate");  // the Ferrari–Canny entry point says why
    CHECK_FALSE(q.force_closure);
  }
  SECTION("too few points, dimension outside 3..6, more than 128 points, a NaN") {
    CHECK_FALSE(expanding_polytope_min_offset(Eigen::MatrixXd::Identity(4, 4)).has_value());
    CHECK_FALSE(expanding_polytope_min_offset(Eigen::MatrixXd::Random(7, 30)).has_value());
    CHECK_FALSE(expanding_polytope_min_offset(Eigen::MatrixXd::Random(2, 30)).has_value());
    CHECK_FALSE(expanding_polytope_min_offset(Eigen::MatrixXd::Random(6, 129)).has_value());
    Eigen::MatrixXd nan = Eigen::MatrixXd::Random(6, 20);
    nan(2, 5) = std::numeric_limits<double>::quiet_NaN();
    CHECK_FALSE(expanding_polytope_min_offset(nan).has_value());
  }
  SECTION("more than 128 wrenches: the Ferrari–Canny quality falls back to Qhull") {
    Grasp g = random_grasp(rng, 3, 5, 0.3);
    FerrariCannyOptions many, qhull;
    many.cone_edges = 32;  // 160 wrenches
    qhull.cone_edges = 32;
    qhull.hull_method = HullMethod::Qhull;
    CHECK(ferrari_canny(g, many).quality == Approx(ferrari_canny(g, qhull).quality).epsilon(1e-12));
  }
}

TEST_CASE("Wrench-set quality is positively homogeneous, also near the overflow threshold",
          "[grasp][expanding_polytope]") {
  // q(s W) = s q(W): the set is scaled to unit norm before any hull work, so wrenches of norm
  // 1e200 (whose squares overflow) give the same answer scaled; a norm beyond the largest
  // double is refused.
  std::mt19937_64 rng(11);
  FerrariCannyOptions options;
  int closure = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Grasp g = random_grasp(rng, 3, 4, 0.5);
    const Eigen::MatrixXd w = gpis::grasp::primitive_wrenches(g, options);
    const auto base = wrench_set_quality(w);
    closure += base.force_closure ? 1 : 0;
    for (double s : {1e-200, 1e200}) {
      INFO("trial " << trial << ", scale " << s);
      const auto scaled = wrench_set_quality(s * w);
      CHECK(scaled.quality / s == Approx(base.quality).epsilon(1e-12).margin(1e-15));
      CHECK(scaled.force_closure == base.force_closure);
      CHECK(scaled.status == base.status);
    }
  }
  CHECK(closure > 5);
  Eigen::MatrixXd huge = Eigen::MatrixXd::Constant(6, 10, 1e308);
  huge.col(0) *= -1.0;
  CHECK_THROWS_AS(wrench_set_quality(huge), gpis::Error);
}

TEST_CASE("Wrench-set inputs the fuzzer found (tests/fuzz/regressions/fuzz_wrench_set) now finish",
          "[grasp][expanding_polytope]") {
  // Decoded as fuzz_wrench_set does: one byte (dimension - 3), then doubles column by column.
  // wolfe_minor_cycle_timeout.bin: 7 wrenches in 6-D with subnormal entries; Wolfe's minor cycle
  // dropped no point under rounding and cycled for ever (it now always drops the lightest).
  const std::filesystem::path folder =
      std::filesystem::path(GPIS_SOURCE_DIR) / "tests" / "fuzz" / "regressions" / "fuzz_wrench_set";
  int replayed = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    std::ifstream in(entry.path(), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    REQUIRE(!bytes.empty());
    const int dim = 3 + static_cast<unsigned char>(bytes[0]) % 4;
    const std::size_t count = (bytes.size() - 1) / (sizeof(double) * static_cast<std::size_t>(dim));
    Eigen::MatrixXd wrenches(dim, static_cast<Eigen::Index>(count));
    std::memcpy(wrenches.data(), bytes.data() + 1, sizeof(double) * static_cast<std::size_t>(wrenches.size()));
    INFO(entry.path().filename().string());
    for (HullMethod method : {HullMethod::Expanding, HullMethod::Qhull}) {
      const auto q = wrench_set_quality(wrenches, method);
      CHECK(std::isfinite(q.quality));
      CHECK(q.force_closure == (q.quality > 0.0));
    }
    ++replayed;
  }
  CHECK(replayed >= 1);
}
