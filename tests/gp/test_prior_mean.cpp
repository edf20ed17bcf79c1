// The ellipsoid prior mean: its fit, its value and gradient (closed form on a sphere, finite
// differences elsewhere), the GP's predictions far from the data, and the model file.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <random>

#include "cli/cli_runner.h"
#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/model_io.h"

using namespace gpis::gp;

namespace {

constexpr double kPi = 3.14159265358979323846;

// n points on the ellipsoid with centre c, axes R and radii r (a Fibonacci sphere, stretched).
Eigen::MatrixXd ellipsoid_points(const Eigen::Vector3d& c, const Eigen::Matrix3d& R, const Eigen::Vector3d& r, int n) {
  Eigen::MatrixXd P(3, n);
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, phi = i * kPi * (3.0 - std::sqrt(5.0));
    const double s = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d unit(s * std::cos(phi), s * std::sin(phi), z);
    P.col(i) = c + R * unit.cwiseProduct(r);
  }
  return P;
}

Eigen::Matrix3d rotation() {
  return (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace

TEST_CASE("ellipsoid prior: the fit recovers a full ellipsoid and the value is the distance on a sphere",
          "[prior_mean]") {
  const Eigen::Vector3d c(0.5, 0.4, 0.6), r(0.1, 0.15, 0.2);
  const PriorMean m = PriorMean::FitEllipsoid(ellipsoid_points(c, rotation(), r, 2000));
  CHECK((m.center - c).norm() < 2e-3);
  // radii come out sorted by the eigenvalues (ascending)
  for (int i = 0; i < 3; ++i) CHECK(m.radii[i] == Approx(r[i]).margin(2e-3));
  // On the ellipsoid m = 0, inside < 0, outside > 0.
  const Eigen::MatrixXd on = ellipsoid_points(c, rotation(), r, 50);
  for (int i = 0; i < on.cols(); ++i) CHECK(std::abs(m.ellipsoid_at(on.col(i).data(), nullptr)) < 5e-3);
  CHECK(m.ellipsoid_at(c.data(), nullptr) < 0.0);
  const Eigen::Vector3d far = c + Eigen::Vector3d(1.0, 0.0, 0.0);
  CHECK(m.ellipsoid_at(far.data(), nullptr) > 0.5);

  // An elongated one (radii 0.25, 0.1, 0.1: the dumbbell's extent): the one-view fit raises the
  // thin radii to half the largest; seen from around (AsSeen) they stay as seen.
  const Eigen::Vector3d thin(0.1, 0.1, 0.25);
  const Eigen::MatrixXd rod = ellipsoid_points(c, rotation(), thin, 2000);
  const PriorMean raised = PriorMean::FitEllipsoid(rod);
  const PriorMean seen = PriorMean::FitEllipsoid(rod, PriorMean::Extent::AsSeen);
  CHECK(raised.radii.minCoeff() == Approx(0.125).margin(2e-3));
  CHECK(seen.radii.minCoeff() == Approx(0.1).margin(2e-3));
  CHECK(seen.radii.maxCoeff() == Approx(0.25).margin(2e-3));
  CHECK((seen.center - c).norm() < 2e-3);
  PriorMean::EllipsoidPlacement placed;
  const PriorMean seen_placed = PriorMean::FitEllipsoid(rod, Eigen::MatrixXd::Constant(3, 1, 5.0), &placed, PriorMean::Extent::AsSeen);
  CHECK(placed.raised == 0);
  CHECK(seen_placed.radii == seen.radii);

  // A sphere: m(x) = |x - c| - r exactly, with gradient (x - c) / |x - c|.
  PriorMean sphere;
  sphere.kind = PriorMean::Kind::Ellipsoid;
  sphere.center = c;
  sphere.axes = rotation();
  sphere.radii = Eigen::Vector3d::Constant(0.2);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> box(-0.6, 0.6);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d x = c + Eigen::Vector3d(box(rng), box(rng), box(rng));
    Eigen::Vector3d g;
    const double value = sphere.ellipsoid_at(x.data(), g.data());
    if ((x - c).norm() < 1e-3) continue;
    CHECK(value == Approx((x - c).norm() - 0.2).margin(1e-12));
    CHECK((g - (x - c).normalized()).norm() < 1e-12);
  }
}

TEST_CASE("ellipsoid prior: the gradient equals central differences, and the distance grows along every axis",
          "[prior_mean]") {
  PriorMean m;
  m.kind = PriorMean::Kind::Ellipsoid;
  m.center = Eigen::Vector3d(0.5, 0.5, 0.5);
  m.axes = rotation();
  m.radii = Eigen::Vector3d(0.08, 0.12, 0.3);
  m.validate(3);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> box(-0.8, 0.8);
  int checked = 0;
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d x = m.center + Eigen::Vector3d(box(rng), box(rng), box(rng));
    Eigen::Vector3d g;
    const double value = m.ellipsoid_at(x.data(), g.data());
    if (value <= -0.08 + 1e-3) continue;  // the flat core and its edge
    const double h = 1e-6;
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d a = x, b = x;
      a[i] += h;
      b[i] -= h;
      const double fd = (m.ellipsoid_at(a.data(), nullptr) - m.ellipsoid_at(b.data(), nullptr)) / (2 * h);
      CHECK(g[i] == Approx(fd).margin(1e-6));
    }
    ++checked;
  }
  CHECK(checked > 100);
  // Far along each principal axis, m grows like the distance beyond the radius (the scaled
  // algebraic distance would grow like r_min / r_i of it).
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d x = m.center + (m.radii[i] + 1.0) * m.axes.col(i);
    CHECK(m.ellipsoid_at(x.data(), nullptr) == Approx(1.0).epsilon(1e-9));
  }
  // The core: the value is -r_min there, with a zero gradient.
  Eigen::Vector3d g;
  CHECK(m.ellipsoid_at(m.center.data(), g.data()) == Approx(-0.08));
  CHECK(g.norm() == 0.0);
}

TEST_CASE("ellipsoid prior: a raised radius is placed behind the seen cap, away from the free space",
          "[prior_mean]") {
  // A cap of half-angle 60 degrees of a sphere (centre c, radius 0.2) seen along +y: 0.35 wide,
  // 0.1 deep, so the depth radius is raised from 0.05 to 0.087 and the extent fit centres it on the
  // cap, 0.037 in front of where the cap's own curvature would put it. Free space: 1 to 5 cm in
  // front of every hit, along the ray.
  const Eigen::Vector3d c(0.5, 0.5, 0.5), ray = Eigen::Vector3d::UnitY();
  const double r = 0.2;
  const Eigen::MatrixXd sphere = ellipsoid_points(c, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Constant(r), 4000);
  std::vector<Eigen::Vector3d> cap, free;
  for (int i = 0; i < sphere.cols(); ++i) {
    const Eigen::Vector3d p = sphere.col(i);
    if ((p - c).dot(-ray) < r * std::cos(kPi / 3)) continue;
    cap.push_back(p);
    for (double t : {0.01, 0.03, 0.05}) free.push_back(p - t * ray);
  }
  const auto columns = [](const std::vector<Eigen::Vector3d>& v) {
    Eigen::MatrixXd M(3, static_cast<Eigen::Index>(v.size()));
    for (std::size_t j = 0; j < v.size(); ++j) M.col(static_cast<Eigen::Index>(j)) = v[j];
    return M;
  };
  const Eigen::MatrixXd S = columns(cap), F = columns(free);
  const PriorMean extent = PriorMean::FitEllipsoid(S);
  PriorMean::EllipsoidPlacement placed;
  const PriorMean m = PriorMean::FitEllipsoid(S, F, &placed);
  // The same axes and radii; one radius raised, the depth axis (along the ray).
  CHECK(m.radii == extent.radii);
  CHECK(m.axes == extent.axes);
  Eigen::Index depth_axis = 0;
  extent.axes.transpose().cwiseAbs().col(1).maxCoeff(&depth_axis);  // the axis closest to y
  CHECK(extent.radii[depth_axis] == Approx(0.5 * extent.radii.maxCoeff()));
  CHECK(placed.raised == 1);
  // The centre moved along that axis only, away from the camera, and the free space came out.
  for (Eigen::Index i = 0; i < 3; ++i)
    if (i != depth_axis) CHECK(placed.shift[i] == 0.0);
  const Eigen::Vector3d moved = m.center - extent.center;
  CHECK(moved.dot(ray) > 0.02);
  CHECK((moved - moved.dot(ray) * ray).norm() < 1e-3);
  CHECK(placed.outside_inside_before > 0.3);
  CHECK(placed.outside_inside_after < 0.5 * placed.outside_inside_before);
  CAPTURE(placed.outside_inside_before, placed.outside_inside_after, moved.transpose());
  // The seen extent stays within the ellipsoid's along the axis; without free space nothing moves.
  const Eigen::VectorXd along = (S.colwise() - m.center).transpose() * m.axes.col(depth_axis);
  CHECK(along.cwiseAbs().maxCoeff() <= m.radii[depth_axis] * (1.0 + 1e-9));
  const PriorMean unplaced = PriorMean::FitEllipsoid(S, Eigen::MatrixXd(3, 0), &placed);
  CHECK(unplaced.center == extent.center);
  CHECK(placed.shift.isZero(0.0));
  CHECK(placed.raised == 0);
  CHECK_THROWS_WITH(PriorMean::FitEllipsoid(S, Eigen::MatrixXd::Zero(2, 4)), Catch::Contains("must be 3-D"));
}

TEST_CASE("ellipsoid prior: bad parameters are usage errors", "[prior_mean]") {
  CHECK_THROWS_AS(PriorMean::FitEllipsoid(Eigen::MatrixXd::Zero(3, 2)), gpis::Error);
  CHECK_THROWS_WITH(PriorMean::FitEllipsoid(Eigen::MatrixXd::Zero(3, 10)), Catch::Contains("do not span"));
  PriorMean m;
  m.kind = PriorMean::Kind::Ellipsoid;
  m.center = Eigen::Vector3d::Zero();
  m.axes = Eigen::Matrix3d::Identity();
  m.radii = Eigen::Vector3d(0.1, 0.0, 0.1);
  CHECK_THROWS_WITH(m.validate(3), Catch::Contains("radii finite and > 0"));
  m.radii = Eigen::Vector3d::Constant(0.1);
  m.axes(0, 1) = 0.5;
  CHECK_THROWS_WITH(m.validate(3), Catch::Contains("not orthonormal"));
  m.axes = Eigen::Matrix3d::Identity();
  CHECK_THROWS_WITH(m.validate(2), Catch::Contains("2-D"));
}

TEST_CASE("a GP with the ellipsoid prior returns to it far from the data, in every prediction, and saves it",
          "[prior_mean]") {
  // Observations on one cap of a sphere of radius 0.2 (f = 0), seen from +z only.
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  Eigen::MatrixXd P = ellipsoid_points(c, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Constant(0.2), 400);
  std::vector<int> cap;
  for (int i = 0; i < P.cols(); ++i)
    if (P(2, i) > 0.62) cap.push_back(i);
  TrainingData d;
  d.dim = 3;
  d.X.resize(3, static_cast<Eigen::Index>(cap.size()));
  for (std::size_t j = 0; j < cap.size(); ++j) d.X.col(static_cast<Eigen::Index>(j)) = P.col(cap[j]);
  d.y = Eigen::VectorXd::Zero(d.X.cols());
  d.noise_var = Eigen::VectorXd::Constant(d.X.cols(), 1e-6);
  GpOptions o;
  o.mean.kind = PriorMean::Kind::Ellipsoid;
  o.mean.center = c;
  o.mean.axes = Eigen::Matrix3d::Identity();
  o.mean.radii = Eigen::Vector3d::Constant(0.2);
  auto kernel = Kernel::Create("wendland2", 3);
  Eigen::VectorXd theta = kernel->log_params();
  theta << std::log(0.05), std::log(0.1);
  kernel->set_log_params(theta);
  GaussianProcess gp(std::move(kernel), d, o);
  gp.fit();
  // Beyond the support (0.1) of every observation, the posterior is the prior: the sphere's SDF.
  Eigen::MatrixXd Q(3, 4);
  Q << 0.5, 0.5, 0.05, 0.95,  //
      0.5, 0.5, 0.5, 0.5,     //
      0.2, 0.5, 0.5, 0.5;
  const Prediction p = gp.predict(Q, true);
  const JointPrediction j = gp.predict_joint(Q, true);
  const Eigen::VectorXd mean = gp.predict_mean(Q);
  for (int t = 0; t < 4; ++t) {
    const Eigen::Vector3d x = Q.col(t);
    const double sdf = (x - c).norm() - 0.2;
    CHECK(p.mean[t] == Approx(sdf).margin(1e-12));
    CHECK(j.mean[t] == Approx(sdf).margin(1e-12));
    CHECK(mean[t] == Approx(sdf).margin(1e-12));
    if ((x - c).norm() > 1e-9) {
      const Eigen::Vector3d n = (x - c).normalized();
      CHECK((p.gradient.col(t) - n).norm() < 1e-12);
      CHECK((j.mean.segment(4 + 3 * t, 3) - n).norm() < 1e-12);
    }
  }
  CHECK(gp.prior_mean_at(Q, true).isApprox(j.mean - gp.cross_covariance(Q, true).transpose() * gp.alpha(), 1e-12));
  // Near the data the posterior follows the observations (f ~ 0 on the cap).
  const Eigen::Vector3d top = c + Eigen::Vector3d(0.0, 0.0, 0.2);
  CHECK(std::abs(gp.predict_mean(top)[0]) < 1e-3);

  // The model file keeps the ellipsoid: the same predictions after a round trip.
  const std::filesystem::path dir = gpis::cli_test::scratch_root();
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "ellipsoid_prior_model.json").string();
  save_model(path, gp);
  const GaussianProcess loaded = load_model(path);
  CHECK(loaded.options().mean.kind == PriorMean::Kind::Ellipsoid);
  CHECK((loaded.predict_mean(Q) - mean).norm() < 1e-12);
}
