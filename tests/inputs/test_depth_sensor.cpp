// Simulated depth sensor: determinism, first hits only, noise model, free space.
#include <catch2/catch.hpp>

#include <cmath>

#include "gpis/error.h"
#include "gpis/inputs/depth_sensor.h"
#include "gpis/inputs/objects.h"

using namespace gpis::inputs;

namespace {

// Checks that hold for any view: surface points within noise of the surface,
// hits are first hits, free points are outside and their values upper bounds.
void check_view(const std::string& object, const DepthView& v, const DepthSensorOptions& o) {
  const int dim = find_object(object).dim;
  const auto& d = v.data;
  REQUIRE(v.num_surface > 0);
  REQUIRE(d.num_values() == v.num_surface + v.num_free + v.num_interior);
  REQUIRE(v.camera_positions.cols() == o.views);
  const Eigen::MatrixXd surf = d.X.leftCols(v.num_surface);
  const Eigen::VectorXd f_obs = signed_distance(object, surf);
  const Eigen::VectorXd f_hit = signed_distance(object, v.true_hits);
  const double scale = (find_object(object).workspace_upper - find_object(object).workspace_lower).maxCoeff();
  for (Eigen::Index i = 0; i < v.num_surface; ++i) {
    const double sigma = v.surface_sigma(i);
    REQUIRE(d.y(i) == 0.0);
    REQUIRE(d.noise_var(i) == Approx(sigma * sigma));
    // f is 1-Lipschitz, so |f(observed)| <= |eps|, and |eps| < 5 sigma fails with
    // probability 6e-7 per point: over a few thousand points, never for a fixed seed.
    REQUIRE(std::abs(f_obs(i)) <= 5.0 * sigma + 1e-9 * scale);
    REQUIRE(std::abs(f_hit(i)) <= 1e-8 * scale);
    // The hit is the first along its ray: the segment before it is outside.
    const Eigen::VectorXd cam = v.camera_positions.col(v.surface_camera(i));
    Eigen::MatrixXd seg(dim, 199);
    for (int s = 0; s < 199; ++s) seg.col(s) = cam + (s + 1) / 200.0 * (v.true_hits.col(i) - cam);
    REQUIRE(signed_distance(object, seg).minCoeff() > 0.0);
    // noise model sigma(z) = sigma0 + k z^2
    // The optical axis: the first view's, or (the default look-at) towards the centre.
    const Eigen::VectorXd axis = v.surface_camera(i) == 0
                                     ? v.camera_direction
                                     : Eigen::VectorXd((find_object(object).center - cam).normalized());
    const double z = (v.true_hits.col(i) - cam).dot(axis);
    REQUIRE(v.depths(i) == Approx(z));
    if (o.sigma0 >= 0.0 && o.depth_coeff >= 0.0) REQUIRE(sigma == Approx(o.sigma0 + o.depth_coeff * z * z));
    REQUIRE(v.normals.col(i).norm() == Approx(1.0));
  }
  const double max_sigma = v.surface_sigma.maxCoeff();
  const Eigen::MatrixXd free = d.X.middleCols(v.num_surface, v.num_free);
  const Eigen::VectorXd f_free = signed_distance(object, free);
  for (Eigen::Index j = 0; j < v.num_free; ++j) {
    const double y = d.y(v.num_surface + j);
    REQUIRE(f_free(j) > 0.0);  // before the first hit: outside
    REQUIRE(y >= 0.0);
    REQUIRE(d.noise_var(v.num_surface + j) > 0.0);
    // d_obs is an upper bound of f up to the surface noise: f <= d_obs + |eps|
    // (and the cap truncates it, like a TSDF).
    const double cap = o.free_space_truncation;
    REQUIRE(y >= std::min(f_free(j), cap) - 5.0 * max_sigma);
    // on its own ray, before the hit
    const Eigen::VectorXd hit = v.true_hits.col(v.free_ray(j));
    const Eigen::VectorXd cam = v.camera_positions.col(v.surface_camera(v.free_ray(j)));
    const Eigen::VectorXd to_hit = hit - cam, to_free = free.col(j) - cam;
    REQUIRE(to_free.norm() < to_hit.norm());
    REQUIRE(to_free.normalized().dot(to_hit.normalized()) == Approx(1.0).epsilon(1e-12));
  }
  // Interior points (objects thicker than the band): behind their hit on its ray, inside but for
  // rays that leave the object again within the band (near a silhouette edge), and
  // y = -min(d_obs, depth behind) is a lower bound of f up to the surface noise.
  const Eigen::MatrixXd inner = d.X.rightCols(v.num_interior);
  const Eigen::VectorXd f_inner = signed_distance(object, inner);
  Eigen::Index outside = 0;
  for (Eigen::Index j = 0; j < v.num_interior; ++j) {
    const Eigen::Index row = v.num_surface + v.num_free + j;
    const double y = d.y(row);
    outside += f_inner(j) >= 0.0;
    REQUIRE(f_inner(j) < 0.01);
    REQUIRE(y < 0.0);
    REQUIRE(f_inner(j) >= y - 5.0 * max_sigma);
    REQUIRE(d.noise_var(row) > 0.0);
    const Eigen::VectorXd hit = v.true_hits.col(v.interior_ray(j));
    const Eigen::VectorXd cam = v.camera_positions.col(v.surface_camera(v.interior_ray(j)));
    const Eigen::VectorXd to_hit = hit - cam, to_inner = inner.col(j) - cam;
    REQUIRE(to_inner.norm() > to_hit.norm());
    REQUIRE(to_inner.norm() <= to_hit.norm() + 0.01 + 1e-12);
    REQUIRE(to_inner.normalized().dot(to_hit.normalized()) == Approx(1.0).epsilon(1e-12));
  }
  CHECK(outside <= v.num_interior / 50);
}

}  // namespace

TEST_CASE("2-D depth view of a circle: first hits on the visible side", "[depth]") {
  DepthSensorOptions o;
  o.position = Eigen::Vector2d(13.0, -23.0);
  o.look_at = Eigen::Vector2d(13.0, 13.0);
  o.fov_deg = 30.0;
  o.num_rays = 101;
  o.sigma0 = 0.02;
  o.depth_coeff = 1e-4;
  o.free_space_samples = 3;
  o.free_space_range = 3.0;
  o.free_space_truncation = 3.0;
  o.seed = 9;
  const DepthView v = simulate_depth_view("circle", o);
  check_view("circle", v, o);
  CHECK(v.num_rays == 101);
  // The circle (radius 7 at distance 36) subtends 2 asin(7/36) = 22.4 deg of the
  // 30 deg fan: about 101 * 22.4 / 30 = 75 rays hit.
  const double subtended = 2.0 * std::asin(7.0 / 36.0) * 180.0 / 3.14159265358979323846;
  CHECK(std::abs(static_cast<double>(v.num_surface) - 101.0 * subtended / 30.0) <= 1.0);
  // Closed-form first hit t_in of each ray on |o + t d - c| = 7, and only the
  // visible side: (p - c) . (o - p) >= 0 for every hit.
  const Eigen::Vector2d cam(13.0, -23.0), c(13.0, 13.0);
  for (Eigen::Index i = 0; i < v.num_surface; ++i) {
    const Eigen::Vector2d p = v.true_hits.col(i);
    const Eigen::Vector2d dir = (p - cam).normalized();
    const double b = dir.dot(cam - c);
    const double t_in = -b - std::sqrt(b * b - ((cam - c).squaredNorm() - 49.0));
    CHECK((p - cam).norm() == Approx(t_in).epsilon(1e-9));
    CHECK((p - c).dot(cam - p) >= -1e-9);
    CHECK(p.y() <= 13.0);
  }
}

TEST_CASE("depth view is deterministic for a seed", "[depth]") {
  DepthSensorOptions o;
  o.seed = 3;
  const auto a = simulate_depth_view("stapler", o), b = simulate_depth_view("stapler", o);
  CHECK(a.data.X == b.data.X);
  CHECK(a.data.y == b.data.y);
  CHECK(a.data.noise_var == b.data.noise_var);
  CHECK(a.normals == b.normals);
  o.seed = 4;
  const auto c = simulate_depth_view("stapler", o);
  CHECK(c.true_hits == a.true_hits);  // same pose, same rays
  CHECK(c.data.X != a.data.X);        // different noise
}

TEST_CASE("3-D depth view of the mug: noise model and free space", "[depth]") {
  DepthSensorOptions o;
  o.position = Eigen::Vector3d(0.5, -0.4, 0.9);
  o.image_width = 48;
  o.image_height = 36;
  o.fov_deg = 40.0;
  o.sigma0 = 2e-3;
  o.depth_coeff = 3e-3;
  o.free_space_range = 0.05;
  o.free_space_truncation = 0.05;
  o.normals_as_gradients = true;
  o.seed = 17;
  const DepthView v = simulate_depth_view("mug", o);
  check_view("mug", v, o);
  REQUIRE(v.num_surface > 300);
  CHECK(v.data.num_gradients() == v.num_surface);
  // Displacements along the ray, divided by sigma(z), are iid N(0, 1): mean
  // within 4/sqrt(m), variance within 4 sqrt(2/(m-1)) of 1.
  const Eigen::Index m = v.num_surface;
  Eigen::VectorXd zs(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::Vector3d dir = (v.true_hits.col(i) - v.camera_position).normalized();
    const Eigen::Vector3d disp = v.data.X.col(i) - v.true_hits.col(i);
    CHECK((disp - disp.dot(dir) * dir).norm() < 1e-12);  // along the ray only
    zs(i) = disp.dot(dir) / v.surface_sigma(i);
  }
  const double mean = zs.mean();
  const double var = (zs.array() - mean).square().sum() / static_cast<double>(m - 1);
  CHECK(std::abs(mean) < 4.0 / std::sqrt(static_cast<double>(m)));
  CHECK(std::abs(var - 1.0) < 4.0 * std::sqrt(2.0 / static_cast<double>(m - 1)));
  // Observed normals are near the true ones (noise 0.05 per component).
  const Eigen::MatrixXd n_true = sdf_gradient("mug", v.true_hits);
  for (Eigen::Index i = 0; i < m; ++i) CHECK((v.normals.col(i) - n_true.col(i)).norm() < 0.4);
  // The far side of the outer wall (behind the cup from a camera at y = -0.4) is
  // never seen: every hit beyond the cavity's far wall (y > 0.605) is on the rim top.
  for (Eigen::Index i = 0; i < m; ++i) {
    if (v.true_hits(1, i) > 0.606) CHECK(v.true_hits(2, i) > 0.68 - 1e-6);
  }
}

TEST_CASE("fused depth views of the box: cameras all around and an interior band", "[depth]") {
  DepthSensorOptions o = fused_depth_views(4, 5);
  o.image_width = 32;
  o.image_height = 24;
  const DepthView v = simulate_depth_view("box", o);
  check_view("box", v, o);
  CHECK(v.num_interior == v.num_surface);  // one per hit, all kept
  // The four cameras are the first turned by 90 degrees about the vertical through the centre:
  // same height and distance to the axis.
  const Eigen::Vector3d c = find_object("box").center;
  for (int k = 1; k < 4; ++k) {
    CHECK(v.camera_positions(2, k) == Approx(v.camera_positions(2, 0)));
    CHECK((v.camera_positions.col(k) - c).head<2>().norm() ==
          Approx((v.camera_positions.col(0) - c).head<2>().norm()));
  }
  // Every vertical face is seen: hits on x = 0.3, x = 0.7, y = 0.38 and y = 0.62 (box 0.4 x 0.24).
  int faces[4] = {0, 0, 0, 0};
  for (Eigen::Index i = 0; i < v.num_surface; ++i) {
    const Eigen::Vector3d p = v.true_hits.col(i);
    faces[0] += std::abs(p.x() - 0.3) < 1e-6;
    faces[1] += std::abs(p.x() - 0.7) < 1e-6;
    faces[2] += std::abs(p.y() - 0.38) < 1e-6;
    faces[3] += std::abs(p.y() - 0.62) < 1e-6;
  }
  for (int f : faces) CHECK(f > 20);
  // One view of the fused set is the single view with the same seed.
  DepthSensorOptions one = o;
  one.views = 1;
  one.interior_samples = 0;
  const DepthView single = simulate_depth_view("box", one);
  CHECK(single.num_interior == 0);
  CHECK(single.num_surface == (v.surface_camera.array() == 0).count());
  o.views = 0;
  CHECK_THROWS_WITH(simulate_depth_view("box", o), Catch::Contains("views must be in 1..64"));
}

TEST_CASE("a pose that sees nothing is an input error", "[depth]") {
  DepthSensorOptions o;
  o.position = Eigen::Vector2d(13.0, -23.0);
  o.look_at = Eigen::Vector2d(13.0, -50.0);  // looking away
  try {
    simulate_depth_view("marker", o);
    FAIL("expected an error");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Input);
    CHECK_THAT(e.what(), Catch::Contains("camera sees nothing"));
  }
  DepthSensorOptions o3;
  o3.position = Eigen::Vector3d(0.5, 0.5, 3.0);
  o3.look_at = Eigen::Vector3d(0.5, 0.5, 5.0);
  CHECK_THROWS_WITH(simulate_depth_view("box", o3), Catch::Contains("camera sees nothing"));
  // inside the object
  o3.position = Eigen::Vector3d(0.5, 0.5, 0.5);
  CHECK_THROWS_AS(simulate_depth_view("box", o3), gpis::Error);
}
