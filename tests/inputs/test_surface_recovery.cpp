// GPIS fits from the inputs of this library: the analytic SDFs of the bundled
// circle and sphere (recovered within stated tolerances), the four seed
// objects (load and fit; skipped when ../shared is absent), and the 3-D zero
// level set meshed by marching tetrahedra (closed, on the sphere).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <unistd.h>
#include <string>

#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/gp/kernel.h"
#include "gpis/inputs/marching.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/plot.h"
#include "gpis/inputs/point_cloud.h"
#include "gpis/inputs/tsdf.h"

using namespace gpis;
using namespace gpis::inputs;

namespace {

// SE kernel, zero prior mean, fixed hyperparameters; `optimize` then maximises
// the log marginal likelihood (eq. 7) from there, so the posterior sd is the
// model's calibrated uncertainty.
gp::GaussianProcess fit_se(const gp::TrainingData& data, double sigma_f, double length, bool optimize = false) {
  auto k = gp::Kernel::Create("se", data.dim, false);
  k->set_log_params((Eigen::VectorXd(2) << std::log(sigma_f), std::log(length)).finished());
  gp::GpOptions o;
  o.mean.kind = gp::PriorMean::Kind::Zero;
  gp::GaussianProcess g(std::move(k), data, o);
  if (optimize) {
    gp::OptimizerOptions oo;
    oo.restarts = 0;
    oo.threads = 1;
    gp::optimize_hyperparameters(g, oo);
  } else {
    g.fit();
  }
  return g;
}

}  // namespace

TEST_CASE("GPIS of the circle's SDF grid recovers the circle", "[inputs][recovery]") {
  // The analytic SDF (no truncation) at the 25 x 25 nodes of the workspace (h = 1),
  // with sigma = 0.05 per node (the seed objects' noise).
  TsdfOptions t;
  t.truncation = std::numeric_limits<double>::infinity();
  t.noise_std = 0.05;
  t.seed = 3;
  const gp::TrainingData data = render_tsdf("circle", t);
  const gp::GaussianProcess g = fit_se(data, 10.0, 6.0, true);
  Eigen::MatrixXd S(2, 360);
  for (int i = 0; i < 360; ++i) S.col(i) << 13.0 + 7.0 * std::cos(i * M_PI / 180), 13.0 + 7.0 * std::sin(i * M_PI / 180);
  const gp::Prediction p = g.predict(S, true);
  INFO("hyperparameters (log) " << g.log_params().transpose());
  // Tolerance (calibration): |mean| at a true surface point within 4 posterior
  // sd (the noise part of a linear smoother has sd <= the posterior sd; 360
  // points at 4 sd keep the family-wise false-alarm rate near 2%); the level
  // set's distance |mean| / |grad mean| is then within 4 max sd / min |grad|,
  // and that bound must itself be small: below 0.1 h.
  double worst_distance = 0.0, max_sd = 0.0, min_grad = 1e300;
  for (int i = 0; i < 360; ++i) {
    const double sd = std::sqrt(p.variance(i));
    CHECK(std::abs(p.mean(i)) <= 4.0 * sd);
    max_sd = std::max(max_sd, sd);
    min_grad = std::min(min_grad, p.gradient.col(i).norm());
    worst_distance = std::max(worst_distance, std::abs(p.mean(i)) / p.gradient.col(i).norm());
  }
  const double bound = 4.0 * max_sd / min_grad;
  INFO("max distance " << worst_distance << ", max sd " << max_sd << ", min |grad| " << min_grad);
  CHECK(worst_distance <= bound);
  CHECK(bound <= 0.1);
  // The mean's gradient points along the outward normal: its tangential part
  // within 4 posterior sd of that component (its magnitude is not 1: a
  // stationary kernel with l = 6 smooths the cone's kink at the centre).
  for (int i = 0; i < 360; ++i) {
    const Eigen::Vector2d tangent(-std::sin(i * M_PI / 180), std::cos(i * M_PI / 180));
    const Eigen::Matrix2d cov = p.gradient_cov.block(0, 2 * i, 2, 2);
    CHECK(std::abs(p.gradient.col(i).dot(tangent)) <= 4.0 * std::sqrt(tangent.dot(cov * tangent)));
    CHECK(p.gradient.col(i).dot(Eigen::Vector2d(std::cos(i * M_PI / 180), std::sin(i * M_PI / 180))) > 0.0);
  }
}

TEST_CASE("GPIS of the sphere: from its SDF grid and from a surface cloud, marching mesh closed and on the sphere",
          "[inputs][recovery][marching]") {
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  const double r = 0.2;
  // (1) the SDF at the 21^3 nodes of [0, 1]^3 (h = 0.05) within 2 h of the
  // surface (a TSDF truncated at 2 cells, truncated nodes dropped: the band
  // where the SDF is smooth; the cone's kink at the centre is left out), noise 0.05 h.
  TsdfOptions t;
  t.resolution = 21;
  t.truncation = 2.0;
  t.keep_truncated = false;
  t.noise_std = 0.05;
  t.seed = 5;
  const gp::TrainingData grid_data = render_tsdf("sphere", t);
  const gp::GaussianProcess g = fit_se(grid_data, 0.2, 0.1, true);
  Eigen::MatrixXd S(3, 200);
  for (int i = 0; i < 200; ++i) {  // Fibonacci points on the sphere
    const double z = 1.0 - 2.0 * (i + 0.5) / 200, phi = i * M_PI * (3.0 - std::sqrt(5.0));
    S.col(i) = c + r * Eigen::Vector3d(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
  }
  const gp::Prediction p = g.predict(S, true);
  // Calibration: |mean| at a true surface point within 4 posterior sd (the
  // noise part of a linear smoother has sd <= the posterior sd; 200 points at
  // 4 sd keep the family-wise false-alarm rate near 1%). The level set's
  // distance |mean| / |grad mean| is then within 4 max sd / min |grad|.
  double worst_distance = 0.0, max_sd = 0.0, min_grad = 1e300;
  for (int i = 0; i < 200; ++i) {
    const double sd = std::sqrt(p.variance(i));
    CHECK(std::abs(p.mean(i)) <= 4.0 * sd);
    max_sd = std::max(max_sd, sd);
    min_grad = std::min(min_grad, p.gradient.col(i).norm());
    worst_distance = std::max(worst_distance, std::abs(p.mean(i)) / p.gradient.col(i).norm());
  }
  const double level_set_bound = 4.0 * max_sd / min_grad;
  INFO("grid fit: max distance " << worst_distance << ", max sd " << max_sd << ", min |grad| " << min_grad);
  CHECK(worst_distance <= level_set_bound);
  CHECK(level_set_bound <= 0.1 * 0.05);  // and that is a useful recovery: within 0.1 h
  // (2) Marching tetrahedra of the mean on a 31^3 grid over [0.2, 0.8]^3
  // (h_m = 0.02): closed, outward, vertices within the level set's own bound
  // plus the linear-interpolation error 3 h_m^2 / (8 r) = 0.75 mm.
  const TriangleMesh m = zero_level_mesh(g, Eigen::Vector3d::Constant(0.2), Eigen::Vector3d::Constant(0.8), 31);
  CHECK(mesh_topology(m).closed());
  CHECK(mesh_topology(m).misoriented_edges == 0);
  CHECK(mesh_volume(m) > 0.0);
  double worst = 0.0;
  for (Eigen::Index v = 0; v < m.num_vertices(); ++v) worst = std::max(worst, std::abs((m.vertices.col(v) - c).norm() - r));
  INFO("marching mesh: worst radial error " << worst);
  CHECK(worst <= level_set_bound + 3 * 0.02 * 0.02 / (8 * r));

  // (3) 400 surface points with normals -> Carr et al. training set -> GPIS;
  // the level set within 2% of the radius (the offset eps is 1% of the box diagonal).
  PointCloud cloud;
  cloud.dim = 3;
  cloud.points.resize(3, 400);
  cloud.normals.resize(3, 400);
  for (int i = 0; i < 400; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / 400, phi = i * M_PI * (3.0 - std::sqrt(5.0)) + 0.3;
    const Eigen::Vector3d n(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
    cloud.points.col(i) = c + r * n;
    cloud.normals.col(i) = n;
  }
  const gp::TrainingData carr = cloud_to_training(cloud);
  const gp::GaussianProcess gc = fit_se(carr, 0.2, 0.15);
  const gp::Prediction pc = gc.predict(S, true);
  double worst_carr = 0.0;
  for (int i = 0; i < 200; ++i) worst_carr = std::max(worst_carr, std::abs(pc.mean(i)) / pc.gradient.col(i).norm());
  INFO("cloud fit: max distance " << worst_carr);
  CHECK(worst_carr <= 0.02 * r);
}

TEST_CASE("the zero level mesh carries the posterior sigma per vertex, larger on the unseen side",
          "[inputs][recovery][mesh]") {
  // 300 surface points with normals on the half of a sphere facing -x only (the side a camera
  // at -x sees); the other half is unobserved, so the shape is uncertain there.
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  const double r = 0.2;
  PointCloud cloud;
  cloud.dim = 3;
  cloud.points.resize(3, 300);
  cloud.normals.resize(3, 300);
  for (int i = 0; i < 300; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / 300, phi = 0.5 * M_PI + M_PI * (i * 0.6180339887 - std::floor(i * 0.6180339887));
    const Eigen::Vector3d n(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
    cloud.points.col(i) = c + r * n;
    cloud.normals.col(i) = n;
  }
  REQUIRE((cloud.points.row(0).array() <= c.x() + 1e-12).all());
  const gp::GaussianProcess g = fit_se(cloud_to_training(cloud), 0.2, 0.15);
  const TriangleMesh m = zero_level_mesh(g, Eigen::Vector3d::Constant(0.15), Eigen::Vector3d::Constant(0.85), 25);
  REQUIRE(m.num_vertices() > 100);
  REQUIRE(m.quality.size() == m.num_vertices());
  // The quality is the posterior sigma at the vertex.
  const gp::Prediction p = g.predict(m.vertices, false);
  for (Eigen::Index v = 0; v < m.num_vertices(); ++v) REQUIRE(m.quality[v] == Approx(std::sqrt(p.variance[v])).margin(1e-15));
  // Seen side (x < c - r/2) against the unseen side (x > c + r/2): the median sigma is larger there.
  std::vector<double> seen, unseen;
  for (Eigen::Index v = 0; v < m.num_vertices(); ++v) {
    if (m.vertices(0, v) < c.x() - 0.5 * r) seen.push_back(m.quality[v]);
    if (m.vertices(0, v) > c.x() + 0.5 * r) unseen.push_back(m.quality[v]);
  }
  REQUIRE(seen.size() > 10);
  REQUIRE(unseen.size() > 10);
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  INFO("median sigma seen " << median(seen) << ", unseen " << median(unseen));
  CHECK(median(unseen) > 3.0 * median(seen));
}

TEST_CASE("each seed object loads and fits", "[inputs][recovery][seed]") {
  const std::string dir = std::string(GPIS_SHARED_DIR) + "/data/seed-objects";
  for (const char* name : {"marker", "tape", "loofa", "stapler"}) {
    const std::string path = dir + "/" + name + "_observed.csv";
    if (!std::filesystem::exists(path)) {
      WARN("skipped: " << path << " is absent");
      return;
    }
    INFO(name);
    const gp::TrainingData d = gp::read_training_csv(path);
    REQUIRE(d.dim == 2);
    REQUIRE(d.num_values() > 300);
    const gp::GaussianProcess g = fit_se(d, 1.0, 2.0);
    CHECK(g.summary().ok());
    // Clearly inside or outside observed cells (|tsdf| >= 0.5 and more than 3
    // noise sd from 0; the noise column is a variance, up to 4.8 in loofa)
    // keep their sign in the posterior mean: the fit reproduces the observations.
    const Eigen::VectorXd mean = g.predict_mean(d.X);
    Eigen::Index clear = 0, agree = 0;
    for (Eigen::Index j = 0; j < d.num_values(); ++j) {
      if (std::abs(d.y(j)) < 0.5 || std::abs(d.y(j)) <= 3.0 * std::sqrt(d.noise_var(j))) continue;
      ++clear;
      agree += (mean(j) > 0) == (d.y(j) > 0);
    }
    CHECK(clear > 0);  // loofa's large noise leaves few clear cells
    for (Eigen::Index j = 0; j < d.num_values(); ++j) {
      if (std::abs(d.y(j)) >= 0.5 && std::abs(d.y(j)) > 3.0 * std::sqrt(d.noise_var(j)) && (mean(j) > 0) != (d.y(j) > 0)) {
        UNSCOPED_INFO("cell " << d.X.col(j).transpose() << " y " << d.y(j) << " var " << d.noise_var(j) << " mean " << mean(j));
      }
    }
    CHECK(agree == clear);
  }
}

// Found by scripts/sanitize.sh (Debug, Eigen assertions on): with no gradient observations
// grad_X is 0 x 0, and the box was built with a comma initializer that asserts on it.
TEST_CASE("default plot box: with and without gradient observations (0 x 0 grad_X)", "[inputs][plot]") {
  gp::TrainingData d;
  d.dim = 2;
  d.X.resize(2, 3);
  d.X << 0.0, 1.0, 2.0,
         0.0, 4.0, 1.0;
  d.y = Eigen::Vector3d(0.0, 0.5, -0.5);
  d.noise_var = Eigen::Vector3d::Constant(0.01);
  REQUIRE(d.grad_X.rows() == 0);
  REQUIRE(d.grad_X.cols() == 0);
  d.validate();
  Eigen::VectorXd lo, hi;
  default_plot_box(fit_se(d, 1.0, 1.0), &lo, &hi);
  REQUIRE(lo.size() == 2);
  REQUIRE(hi.size() == 2);
  CHECK(lo(0) == Approx(-0.1));  // 5% of the extent (2, 4) as padding
  CHECK(hi(0) == Approx(2.1));
  CHECK(lo(1) == Approx(-0.2));
  CHECK(hi(1) == Approx(4.2));

  d.grad_X = (Eigen::MatrixXd(2, 1) << 6.0, -4.0).finished();  // gradients widen the box
  d.grad = (Eigen::MatrixXd(2, 1) << 1.0, 0.0).finished();
  d.grad_noise_var = Eigen::VectorXd::Constant(1, 0.01);
  d.validate();
  default_plot_box(fit_se(d, 1.0, 1.0), &lo, &hi);
  CHECK(lo(0) == Approx(-0.3));
  CHECK(hi(0) == Approx(6.3));
  CHECK(lo(1) == Approx(-4.4));
  CHECK(hi(1) == Approx(4.4));
}

TEST_CASE("gpis plot: a PNG and an SVG of a 2-D GPIS and a slice of a 3-D one", "[inputs][plot]") {
  if (std::system("gnuplot --version > /dev/null 2>&1") != 0) {
    WARN("skipped: gnuplot is not installed");
    return;
  }
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("gpis_test_plot_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  TsdfOptions t;
  t.noise_std = 0.05;
  const gp::GaussianProcess g = fit_se(render_tsdf("tape", t), 1.0, 2.0);
  const std::string png = (dir / "tape.png").string(), svg = (dir / "tape.svg").string();
  PlotOptions o;
  o.resolution = 60;
  const PlotSummary s = plot_gpis(g, png, o);
  CHECK(s.grid_points == 3600);
  std::string bytes;
  {
    std::ifstream in(png, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  REQUIRE(bytes.size() > 1000);
  CHECK(bytes.substr(1, 3) == "PNG");
  plot_gpis(g, svg, o);
  {
    std::ifstream in(svg);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    CHECK(text.find("<svg") != std::string::npos);
  }
  CHECK_THROWS_AS(plot_gpis(g, (dir / "x.jpg").string(), o), gpis::Error);
  CHECK(!std::filesystem::exists(dir / "x.jpg"));
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}
