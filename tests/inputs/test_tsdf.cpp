// TSDF rendering: determinism, noise statistics, truncation and thinning, occlusion.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

#include "gpis/error.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

using namespace gpis::inputs;

TEST_CASE("TSDF rendering is deterministic for a seed", "[tsdf]") {
  TsdfOptions o;
  o.seed = 42;
  const auto a = render_tsdf("loofa", o), b = render_tsdf("loofa", o);
  CHECK(a.X == b.X);
  CHECK(a.y == b.y);
  CHECK(a.noise_var == b.noise_var);
  o.seed = 43;
  const auto c = render_tsdf("loofa", o);
  CHECK(c.X == a.X);
  CHECK(c.y != a.y);
  // Dropping nodes does not change the noise the others get.
  o.seed = 42;
  o.keep_truncated = false;
  const auto d = render_tsdf_full("loofa", o);
  TsdfOptions plain;
  plain.seed = 42;
  const auto full = render_tsdf_full("loofa", plain);
  CHECK(d.noisy.values == full.noisy.values);
}

TEST_CASE("TSDF grid is the seed objects' frame", "[tsdf]") {
  const auto r = render_tsdf_full("marker");
  CHECK(r.data.num_values() == 625);
  CHECK(r.spacing == Approx(1.0));
  CHECK(r.data.X.row(0).minCoeff() == Approx(1.0));
  CHECK(r.data.X.row(1).maxCoeff() == Approx(25.0));
  for (Eigen::Index j = 0; j < r.data.X.cols(); ++j) {
    REQUIRE(r.data.X(0, j) == std::round(r.data.X(0, j)));  // integer grid coordinates
  }
  // When the seed data is present, its x,y node set is exactly ours.
  std::ifstream seed(std::string(GPIS_SHARED_DIR) + "/data/seed-objects/marker_full.csv");
  if (!seed) {
    WARN("seed objects absent; frame comparison skipped");
    return;
  }
  std::string line;
  std::getline(seed, line);
  std::set<std::pair<int, int>> seed_nodes, ours;
  while (std::getline(seed, line)) {
    std::istringstream s(line);
    double x = 0, y = 0;
    char comma = 0;
    s >> x >> comma >> y;
    seed_nodes.insert({static_cast<int>(x), static_cast<int>(y)});
  }
  for (Eigen::Index j = 0; j < r.data.X.cols(); ++j) {
    ours.insert({static_cast<int>(r.data.X(0, j)), static_cast<int>(r.data.X(1, j))});
  }
  CHECK(seed_nodes == ours);
}

TEST_CASE("TSDF noise has the stated mean and variance", "[tsdf]") {
  // 3-D, 20^3 = 8000 nodes, all kept. Residuals r_i = y_i - truth_i are iid
  // N(0, sigma^2): the sample mean has sd sigma / sqrt(n) (checked to 4 sd), and
  // s^2 / sigma^2 ~ chi2(n-1)/(n-1) has sd sqrt(2/(n-1)) = 0.0158 (checked to 4 sd).
  TsdfOptions o;
  o.resolution = 20;
  o.noise_std = 0.3;  // grid cells
  o.truncation = 2.0;
  o.seed = 5;
  const auto r = render_tsdf_full("mug", o);
  const double h = 1.0 / 19.0;
  REQUIRE(r.spacing == Approx(h));
  const double sigma = 0.3 * h;
  const Eigen::Index n = r.truth.num_cells();
  REQUIRE(n == 8000);
  REQUIRE(r.data.num_values() == n);
  const Eigen::VectorXd res = r.noisy.values - r.truth.values;
  const double mean = res.mean();
  const double var = (res.array() - mean).square().sum() / static_cast<double>(n - 1);
  CHECK(std::abs(mean) < 4.0 * sigma / std::sqrt(static_cast<double>(n)));
  CHECK(std::abs(var / (sigma * sigma) - 1.0) < 4.0 * std::sqrt(2.0 / static_cast<double>(n - 1)));
  for (Eigen::Index j = 0; j < n; ++j) REQUIRE(r.data.noise_var(j) == Approx(sigma * sigma));
}

TEST_CASE("TSDF truncation, keep and thinning", "[tsdf]") {
  TsdfOptions o;
  o.truncation = 1.5;
  const auto all = render_tsdf_full("stapler", o);
  const Eigen::MatrixXd P = all.truth.points();
  const Eigen::VectorXd exact = signed_distance("stapler", P);
  Eigen::Index truncated = 0, thin3 = 0;
  for (Eigen::Index i = 0; i < P.cols(); ++i) {
    const bool t = std::abs(exact(i)) >= 1.5;
    truncated += t;
    const Eigen::VectorXi idx = all.truth.cell_index(i);
    thin3 += t && idx(0) % 3 == 0 && idx(1) % 3 == 0;
    REQUIRE(all.truth.values(i) == Approx(std::clamp(exact(i), -1.5, 1.5)).margin(1e-12));
  }
  CHECK(truncated > 300);  // most of the grid is far from the stapler
  CHECK(all.selection.truncated == truncated);
  CHECK(all.selection.kept == 625);

  o.keep_truncated = false;
  const auto dropped = render_tsdf_full("stapler", o);
  CHECK(dropped.selection.kept == 625 - truncated);
  const Eigen::VectorXd f_kept = signed_distance("stapler", dropped.data.X);
  CHECK(f_kept.cwiseAbs().maxCoeff() < 1.5);

  o.keep_truncated = true;
  o.thin_truncated_stride = 3;
  const auto thinned = render_tsdf_full("stapler", o);
  CHECK(thinned.selection.kept_truncated == thin3);
  CHECK(thinned.selection.kept == 625 - truncated + thin3);
  // normals: unit where not truncated, zero where truncated
  const Eigen::VectorXd f_thin = signed_distance("stapler", thinned.data.X);
  for (Eigen::Index j = 0; j < f_thin.size(); ++j) {
    REQUIRE(thinned.normals.col(j).norm() == Approx(std::abs(f_thin(j)) < 1.5 ? 1.0 : 0.0).margin(1e-12));
  }

  TsdfOptions one_node;
  one_node.resolution = 1;
  CHECK_THROWS_AS(render_tsdf("stapler", one_node), gpis::Error);
  CHECK_THROWS_AS(render_tsdf("teapot"), gpis::Error);
}

TEST_CASE("TSDF occlusion matches ray-circle intersection", "[tsdf]") {
  // Circle of radius 7 at (13, 13), camera at (13, -23). A node at distance L is
  // observed iff the ray's first entry into the disc t_in (closed form of
  // |o + t d - c| = 7) is absent or t_in >= L - tau.
  TsdfOptions o;
  o.occlude = true;
  o.view_position = Eigen::Vector2d(13.0, -23.0);
  const auto r = render_tsdf_full("circle", o);
  const Eigen::Vector2d cam(13.0, -23.0), c(13.0, 13.0);
  Eigen::Index hidden = 0;
  for (Eigen::Index i = 0; i < r.truth.num_cells(); ++i) {
    const Eigen::Vector2d p = r.truth.point(i);
    const double L = (p - cam).norm();
    const Eigen::Vector2d d = (p - cam) / L;
    const double b = d.dot(cam - c), disc = b * b - ((cam - c).squaredNorm() - 49.0);
    bool seen = true;
    if (disc > 0.0) {
      const double t_in = -b - std::sqrt(disc);
      if (t_in < L - 1.0 - 1e-6) seen = false;
      if (std::abs(t_in - (L - 1.0)) < 1e-6) continue;  // on the rule's boundary: either is right
    }
    hidden += !seen;
    INFO("node " << p.transpose());
    REQUIRE(r.observed[static_cast<std::size_t>(i)] == seen);
  }
  CHECK(hidden > 100);
  CHECK(r.selection.kept == 625 - hidden);
  // Camera inside the object: an error.
  o.view_position = Eigen::Vector2d(13.0, 13.0);
  CHECK_THROWS_AS(render_tsdf("circle", o), gpis::Error);
}
