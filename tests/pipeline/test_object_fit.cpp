// fit_object's choice of back end and kernel (solver/kernel auto), its report, the sparse and dense
// back ends against each other on one compact kernel, and bad input refused before any work.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <set>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "gpis/error.h"
#include "gpis/gp/observation_bins.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/inputs/objects.h"
#include "gpis/pipeline/grasp_job.h"
#include "gpis/pipeline/object_fit.h"
#include "gpis/solvers/solver.h"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace gpis::pipeline;

namespace {

struct Scratch {
  fs::path dir = fs::temp_directory_path() / ("gpis_test_object_fit_" + std::to_string(::getpid()));
  Scratch() { fs::create_directories(dir); }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

// Signed distance |x| - 1 of the unit circle on a 9 x 9 grid over [-1.6, 1.6]^2 (81 rows).
fs::path circle_csv(const fs::path& dir) {
  const fs::path p = dir / "circle.csv";
  std::ofstream f(p);
  f.precision(17);
  f << "x,y,f,noise\n";
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j) {
      const double x = -1.6 + 0.4 * i, y = -1.6 + 0.4 * j;
      f << x << ',' << y << ',' << std::hypot(x, y) - 1.0 << ",0.001\n";
    }
  return p;
}

// Largest absolute difference between the numbers of two JSON documents of the same shape, the
// keys in `skip` left out. Strings and booleans must match.
double max_difference(const json& a, const json& b, const std::set<std::string>& skip, const std::string& where = "") {
  if (a.is_number() && b.is_number()) return std::abs(a.get<double>() - b.get<double>());
  if (a.type() != b.type()) FAIL("type differs at " << where);
  double d = 0;
  if (a.is_object()) {
    REQUIRE(a.size() == b.size());
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (skip.count(it.key())) continue;
      REQUIRE(b.contains(it.key()));
      d = std::max(d, max_difference(it.value(), b[it.key()], skip, where + "/" + it.key()));
    }
  } else if (a.is_array()) {
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, max_difference(a[i], b[i], skip, where + "/" + std::to_string(i)));
  } else {
    INFO("at " << where);
    CHECK(a == b);
  }
  return d;
}

json report(const ObjectSource& source, const std::string& solver, const std::string& kernel) {
  FitSettings fs;
  fs.restarts = 1;
  fs.threads = 1;
  fs.solver.type = solver;
  fs.kernel = kernel;
  const FittedObject fo = fit_object(source, fs);
  const auto spec = default_grasp(fo, 0.5);
  GraspJobOptions jo;
  jo.samples = 0;
  const auto job = run_grasp_job(fo, spec, jo, "", {});
  return grasp_report(fo, spec, job, jo);
}

// A sphere of radius 0.3 about (0.5, 0.5, 0.5) scanned twice from the same pose: each scan has
// m surface samples (f = 0) and m at 1 cm inside (f = -0.01 + 1e-4 per scan), noise sd 1 mm and 2 mm.
ObjectData twice_scanned_sphere(int m) {
  ObjectData od;
  od.name = "twice-scanned sphere";
  od.data.dim = 3;
  od.data.X.resize(3, 4 * m);
  od.data.y.resize(4 * m);
  od.data.noise_var = Eigen::VectorXd::Constant(4 * m, 1e-6);
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  for (int scan = 0; scan < 2; ++scan)
    for (int i = 0; i < m; ++i) {  // a Fibonacci sphere, turned by 0.5 mm / 0.3 for the second scan
      const double z = 1.0 - (2.0 * i + 1.0) / m, r = std::sqrt(1.0 - z * z), phi = 2.399963229728653 * i;
      const Eigen::Vector3d u(r * std::cos(phi), r * std::sin(phi), z);
      const int k = 2 * scan * m + i;
      od.data.X.col(k) = c + 0.3 * u;
      od.data.y[k] = 0.0;
      od.data.X.col(k + m) = c + 0.29 * u;
      od.data.y[k + m] = -0.01 + 1e-4 * scan;
      od.data.noise_var[k] = od.data.noise_var[k + m] = scan == 0 ? 1e-6 : 4e-6;
    }
  od.workspace.lower = Eigen::Vector3d::Constant(0.1);
  od.workspace.upper = Eigen::Vector3d::Constant(0.9);
  od.center = c;
  od.spacing = 0.05;
  return od;
}

}  // namespace

TEST_CASE("choose_fit: auto picks dense on small data and sparse with a compact kernel on large data",
          "[pipeline][object_fit]") {
  for (int dim : {2, 3}) {
    const FitChoice small = choose_fit(kDenseMaxObservations, dim, "auto", "auto");
    CHECK(small.solver == "dense");
    CHECK(small.kernel == "se");
    CHECK(small.reason.find("dense") != std::string::npos);
    const FitChoice large = choose_fit(kDenseMaxObservations + 1, dim, "auto", "auto");
    CHECK(large.solver == "sparse");
    CHECK(large.kernel == (dim == 3 ? "wendland4" : "wendland2"));  // C4 in 3-D: smoother normals
    CHECK(large.reason.find("sparse") != std::string::npos);
    CHECK(choose_fit(100000, dim, "auto", "wendland4").kernel == "wendland4");
  }
  // An explicit back end is kept, and auto's kernel follows it.
  CHECK(choose_fit(10, 2, "sparse", "auto").kernel == "wendland2");
  CHECK(choose_fit(10, 3, "sparse", "auto").kernel == "wendland4");
  CHECK(choose_fit(100000, 3, "sor", "auto").solver == "sor");
  CHECK(choose_fit(100000, 3, "sor", "auto").kernel == "se");
}

TEST_CASE("choose_fit: a kernel the solver cannot use, or an unknown name, is a usage error naming both",
          "[pipeline][object_fit]") {
  try {
    (void)choose_fit(10, 3, "sparse", "se");
    FAIL("accepted --solver sparse --kernel se");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Usage);
    CHECK(std::string(e.what()).find("--kernel se") != std::string::npos);
    CHECK(std::string(e.what()).find("--solver sparse") != std::string::npos);
  }
  CHECK_THROWS_AS(check_fit_names("sparse", "matern52"), gpis::Error);
  CHECK_THROWS_AS(check_fit_names("auto", "nonesuch"), gpis::Error);
  CHECK_THROWS_AS(check_fit_names("nonesuch", "auto"), gpis::Error);
  CHECK_NOTHROW(check_fit_names("auto", "se"));  // auto may still pick dense
  CHECK_NOTHROW(check_fit_names("dense", "wendland2"));
}

TEST_CASE("fit_object: sparse and dense on the same data and compact kernel give the same report",
          "[pipeline][object_fit]") {
  Scratch s;
  const ObjectSource src{"", circle_csv(s.dir).string()};
  const json dense = report(src, "dense", "wendland2");
  const json sparse = report(src, "sparse", "wendland2");
  CHECK(dense["fit"]["solver"] == "dense");
  CHECK(sparse["fit"]["solver"] == "sparse");
  CHECK(dense["fit"]["kernel"] == "wendland2");
  // Everything but what differs by construction (the fit's description, the timings) to 1e-8.
  CHECK(max_difference(dense, sparse, {"fit", "fit_seconds", "analytic_seconds", "local_bound"}) <= 1e-8);
  CHECK(max_difference(dense["local_bound"], sparse["local_bound"], {"gradient", "linearised"}) <= 1e-8);
  // b_loc's gradient is a central difference with step h = 1e-6 (grasp_evaluation.cpp), so inputs
  // (c̄, n̄) that agree to delta (the back ends' rounding, amplified by the optimiser and, for the
  // first-crossing normals, by their pass: measured 5e-12) may give gradients that differ by
  // 2 delta / h (both ends of the difference moved by delta).
  const double delta = std::max(1e-12, max_difference(dense["lines"], sparse["lines"], {}));
  INFO("the lines agree to " << delta);
  CHECK(delta <= 1e-8);
  CHECK(max_difference(dense["local_bound"]["gradient"], sparse["local_bound"]["gradient"], {}) <= 2.0 * delta / 1e-6);
  CHECK(std::abs(dense["local_bound"]["linearised"].get<double>() - sparse["local_bound"]["linearised"].get<double>()) <=
        2.0 * delta / 1e-6);
  CHECK(dense["lines"][0]["missed"] == false);
}

TEST_CASE("fit_object: the report says what auto picked, why, and the hyperparameter method",
          "[pipeline][object_fit]") {
  Scratch s;
  const json r = report({"", circle_csv(s.dir).string()}, "auto", "auto");
  CHECK(r["fit"]["solver"] == "dense");
  CHECK(r["fit"]["kernel"] == "se");
  CHECK(r["fit"]["observations"] == 81);
  CHECK(r["fit"]["reason"].get<std::string>().find("81 observations") != std::string::npos);
  CHECK(r["fit"]["hyperparameters"].get<std::string>().find("multi-start LML") == 0);
}

TEST_CASE("choose_ordering: METIS when the support holds >= kMetisNeighbours observations per row, else AMD",
          "[pipeline][object_fit]") {
  gpis::gp::TrainingData d;
  d.dim = 3;
  const int side = 16;  // a 16^3 grid of spacing 1/15 in the unit cube
  d.X.resize(3, side * side * side);
  for (int i = 0; i < side * side * side; ++i)
    d.X.col(i) << (i % side) / 15.0, (i / side % side) / 15.0, (i / (side * side)) / 15.0;
  d.y = Eigen::VectorXd::Zero(d.X.cols());
  d.noise_var = Eigen::VectorXd::Constant(d.X.cols(), 1e-4);
  auto k = gpis::gp::Kernel::Create("wendland2", 3);
  Eigen::VectorXd theta = k->log_params();
  std::string why;
  theta[1] = std::log(0.05 / k->scaled_support());  // a support radius below the spacing: the point alone
  k->set_log_params(theta);
  CHECK(choose_ordering(d, *k, why) == "amd");
  CHECK_THAT(why, Catch::Contains("ordering amd (1 observations per row in the support < 1000)"));
  theta[1] = std::log(0.9 / k->scaled_support());  // most of the cube
  k->set_log_params(theta);
  CHECK(choose_ordering(d, *k, why) == "metis");
  CHECK_THAT(why, Catch::Contains("ordering metis ("));
  CHECK(choose_ordering(d, *gpis::gp::Kernel::Create("se", 3), why) == "amd");  // no compact support
  CHECK(FitSettings{}.solver.ordering.empty());  // fit_object's rule unless set
}

TEST_CASE("fit_object: the sparse fit's ordering is the rule's unless asked, and the report says which",
          "[pipeline][object_fit]") {
  for (const std::string object : {"sphere", "marker"}) {
    INFO(object);
    FitSettings settings;
    settings.solver.type = "sparse";
    settings.optimize = false;
    settings.views = 0;  // the grid: small
    const FittedObject by_rule = fit_object({object, ""}, settings);
    CHECK_THAT(by_rule.choice.reason, Catch::Contains("observations per row in the support"));
    settings.solver.ordering = "metis";
    const FittedObject asked = fit_object({object, ""}, settings);
    CHECK_THAT(asked.choice.reason, Catch::Contains("--ordering metis as asked"));
    CHECK_THAT(asked.gp->summary().message, Catch::Contains("METIS ordering"));
    // The ordering changes the factor, not the model: the same predictions.
    const Eigen::MatrixXd Q = by_rule.center.replicate(1, 3);
    const auto a = by_rule.gp->predict(Q, true), b = asked.gp->predict(Q, true);
    CHECK((a.mean - b.mean).cwiseAbs().maxCoeff() <= 1e-10);
    CHECK((a.variance - b.variance).cwiseAbs().maxCoeff() <= 1e-10);
  }
}

TEST_CASE("fit_object: a CSV's workspace is its bounding box plus the stated margin", "[pipeline][object_fit]") {
  Scratch s;
  FitSettings fs;
  fs.restarts = 0;
  const FittedObject fo = fit_object({"", circle_csv(s.dir).string()}, fs);
  const double margin = kDataMargin * 3.2;  // the grid spans [-1.6, 1.6]^2
  for (int i = 0; i < 2; ++i) {
    CHECK(fo.workspace.lower[i] == Approx(-1.6 - margin).margin(1e-12));
    CHECK(fo.workspace.upper[i] == Approx(1.6 + margin).margin(1e-12));
  }
  // The default grasp's lines start outside every observation.
  const auto spec = default_grasp(fo, 0.5);
  for (const auto& line : spec.lines) CHECK(std::abs(line.start[0]) > 1.6);
}

TEST_CASE("fit_object: a dense fit larger than the machine's memory is refused with the numbers",
          "[pipeline][object_fit]") {
  const double available = static_cast<double>(gpis::solvers::available_memory_bytes());
  if (!(available > 0)) return;  // unknown: nothing to refuse against
  // 8 n^2 bytes > 1.5 x what is available.
  const long n = static_cast<long>(std::ceil(std::sqrt(1.5 * available / 8.0)));
  Scratch s;
  const fs::path p = s.dir / "big.csv";
  {
    std::ofstream f(p);
    f << "x,y,f,noise\n";
    for (long k = 0; k < n; ++k) f << (k % 1000) * 1e-3 << ',' << (k / 1000) * 1e-3 << ",0.5,0.01\n";
  }
  FitSettings fs;
  fs.solver.type = "dense";
  fs.bin = 0.0;  // every observation (the row budget would merge them first)
  try {
    (void)fit_object({"", p.string()}, fs);
    FAIL("not refused");
  } catch (const gpis::Error& e) {
    INFO(e.what());
    CHECK(e.category() == gpis::ErrorCategory::Numerical);
    CHECK(std::string(e.what()).find("GB available: refused") != std::string::npos);
  }
}

TEST_CASE("fit_object: load_object then fit_object on its data is the one-call fit, and optimize = false keeps the given hyperparameters",
          "[pipeline][object_fit]") {
  Scratch s;
  const ObjectSource source{"", circle_csv(s.dir).string()};
  FitSettings fs;
  fs.restarts = 1;
  fs.threads = 1;
  const FittedObject one = fit_object(source, fs);
  const ObjectData data = load_object(source, fs);
  CHECK(data.data.num_observations() == 81);
  CHECK(data.spacing == Approx(3.2 / 24.0));
  const FittedObject two = fit_object(data, fs);
  CHECK(two.gp->log_params() == one.gp->log_params());
  CHECK(two.workspace.lower == one.workspace.lower);
  CHECK(two.center == one.center);
  CHECK(two.hyperparameter_method == one.hyperparameter_method);

  // Fixed: exactly the given values, fitted once (no LML search), and the report says so.
  FitSettings fixed = fs;
  fixed.optimize = false;
  fixed.initial_log_params = Eigen::Vector3d(std::log(0.5), std::log(0.7), std::log(0.9));
  const FittedObject f = fit_object(data, fixed);
  CHECK(f.gp->log_params() == fixed.initial_log_params);
  CHECK(f.gp->fitted());
  CHECK(f.hyperparameter_method == "fixed (not fitted): as given");
  // The given values start the search when optimize is true: the result differs from them.
  fixed.optimize = true;
  CHECK(fit_object(data, fixed).gp->log_params() != fixed.initial_log_params);
  fixed.initial_log_params = Eigen::Vector2d(0.0, 0.0);
  CHECK_THROWS_WITH(fit_object(data, fixed), Catch::Contains("initial hyperparameters: 2 values for the 3 of kernel se"));
}

TEST_CASE("choose_prior_mean: auto picks the ellipsoid for surface samples and max for a TSDF, names are kept",
          "[pipeline][object_fit]") {
  // A TSDF: the unit circle's signed distance on a grid, no value exactly 0.
  gpis::gp::TrainingData tsdf;
  tsdf.dim = 2;
  tsdf.X.resize(2, 81);
  tsdf.y.resize(81);
  for (int i = 0; i < 81; ++i) {
    tsdf.X.col(i) = Eigen::Vector2d(-1.6 + 0.4 * (i / 9), -1.6 + 0.4 * (i % 9)) + Eigen::Vector2d(1e-3, 2e-3);
    tsdf.y[i] = tsdf.X.col(i).norm() - 1.0;
  }
  tsdf.noise_var = Eigen::VectorXd::Constant(81, 1e-4);
  std::string why;
  CHECK(choose_prior_mean(tsdf, "auto", why).kind == gpis::gp::PriorMean::Kind::MaxObserved);
  CHECK_THAT(why, Catch::Contains("0 of 81 values are 0") && Catch::Contains("a TSDF"));
  // Surface samples: 40 points on the circle (f = 0) and one free-space point each at f = 0.1.
  gpis::gp::TrainingData view;
  view.dim = 2;
  view.X.resize(2, 80);
  view.y.resize(80);
  for (int i = 0; i < 40; ++i) {
    const double a = 2.0 * 3.14159265358979 * i / 40;
    view.X.col(i) = Eigen::Vector2d(3.0 + 0.5 * std::cos(a), 1.0 + 0.5 * std::sin(a));
    view.X.col(40 + i) = Eigen::Vector2d(3.0 + 0.6 * std::cos(a), 1.0 + 0.6 * std::sin(a));
    view.y[i] = 0.0;
    view.y[40 + i] = 0.1;
  }
  view.noise_var = Eigen::VectorXd::Constant(80, 1e-4);
  const gpis::gp::PriorMean m = choose_prior_mean(view, "auto", why);
  REQUIRE(m.kind == gpis::gp::PriorMean::Kind::Ellipsoid);
  CHECK_THAT(why, Catch::Contains("40 of 80 values are 0") && Catch::Contains("ellipsoid of the 40 surface points"));
  CHECK_THAT(why, Catch::Contains("placed by the 40 observations outside (f > 0): no radius raised, not moved"));
  CHECK((m.center - Eigen::Vector2d(3.0, 1.0)).norm() < 1e-9);
  CHECK(m.radii[0] == Approx(0.5).epsilon(0.02));
  CHECK(m.radii[1] == Approx(0.5).epsilon(0.02));
  // Names are kept; a bad one is a usage error.
  CHECK(choose_prior_mean(view, "max", why).kind == gpis::gp::PriorMean::Kind::MaxObserved);
  CHECK_THAT(why, Catch::Contains("--prior-mean max as asked"));
  CHECK(choose_prior_mean(view, "ellipsoid", why).kind == gpis::gp::PriorMean::Kind::Ellipsoid);
  CHECK_THROWS_WITH(choose_prior_mean(tsdf, "ellipsoid", why),
                    Catch::Contains("--prior-mean ellipsoid: needs at least 3 surface points (f = 0) to fit, the data have 0"));
  CHECK(choose_prior_mean(tsdf, "zero", why).kind == gpis::gp::PriorMean::Kind::Zero);
  CHECK_THROWS_WITH(choose_prior_mean(tsdf, "sphere", why), Catch::Contains("--prior-mean: expected auto, max, ellipsoid, zero or a finite number (got 'sphere')"));
  // --views: bundled objects only, 0..64.
  Scratch s;
  FitSettings fs;
  fs.views = 2;
  CHECK_THROWS_WITH(load_object({"", circle_csv(s.dir).string()}, fs), Catch::Contains("--views applies to bundled objects"));
  fs.views = 65;
  CHECK_THROWS_WITH(load_object({"sphere", ""}, fs), Catch::Contains("--views: expected 0"));
}

namespace {

// A sphere (centre c, radius r) seen along +y by parallel rays on a grid over its disc: the hit
// (f = 0), a free-space sample 2 cm before it (f = 0.02) and, with band, an interior sample 1 cm
// behind it (f = -0.01).
gpis::gp::TrainingData hemisphere_view(const Eigen::Vector3d& c, double r, bool band) {
  std::vector<Eigen::Vector3d> X;
  std::vector<double> y;
  for (double dx = -r; dx <= r; dx += r / 20)
    for (double dz = -r; dz <= r; dz += r / 20) {
      const double h2 = r * r - dx * dx - dz * dz;
      if (h2 <= 0.0) continue;
      const Eigen::Vector3d hit(c.x() + dx, c.y() - std::sqrt(h2), c.z() + dz);
      X.push_back(hit);
      y.push_back(0.0);
      X.push_back(hit - 0.02 * Eigen::Vector3d::UnitY());
      y.push_back(0.02);
      if (band) {
        X.push_back(hit + 0.01 * Eigen::Vector3d::UnitY());
        y.push_back(-0.01);
      }
    }
  gpis::gp::TrainingData d;
  d.dim = 3;
  d.X.resize(3, static_cast<Eigen::Index>(X.size()));
  d.y.resize(static_cast<Eigen::Index>(X.size()));
  for (std::size_t i = 0; i < X.size(); ++i) {
    d.X.col(static_cast<Eigen::Index>(i)) = X[i];
    d.y[static_cast<Eigen::Index>(i)] = y[i];
  }
  d.noise_var = Eigen::VectorXd::Constant(d.y.size(), 1e-6);
  return d;
}

}  // namespace

TEST_CASE("choose_prior_mean: a view from one side is completed by symmetry before the ellipsoid fit",
          "[pipeline][object_fit]") {
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  const double r = 0.2;
  std::string why;
  // One side, with the interior band: the rays' direction is found and the half is mirrored.
  const gpis::gp::TrainingData view = hemisphere_view(c, r, true);
  const OneSidedView seen = complete_one_sided_view(view);
  REQUIRE(seen.one_sided);
  CHECK(seen.agreement > 0.99);
  CHECK(seen.direction.dot(Eigen::Vector3d::UnitY()) > 0.999);
  CHECK(seen.plane == Approx(c.y()).margin(0.1 * r));  // the silhouette: the rim at y = c_y
  const gpis::gp::PriorMean m = choose_prior_mean(view, "auto", why);
  REQUIRE(m.kind == gpis::gp::PriorMean::Kind::Ellipsoid);
  CHECK_THAT(why, Catch::Contains("their mirror images (seen from one side"));
  INFO(why);
  // The mirror plane is the farthest seen ring, a little in front of the rim on this grid of
  // r / 20 (0.087 r here): the centre within 0.1 r, the radii within 10 %.
  CHECK((m.center - c).norm() < 0.1 * r);
  for (int k = 0; k < 3; ++k) CHECK(m.radii[k] == Approx(r).epsilon(0.1));
  // Without the completion (no interior band: nothing says which side was seen) the fit is the
  // flat shell in front of the centre that the completion repairs.
  const gpis::gp::TrainingData no_band = hemisphere_view(c, r, false);
  CHECK_FALSE(complete_one_sided_view(no_band).one_sided);
  const gpis::gp::PriorMean shell = choose_prior_mean(no_band, "auto", why);
  CHECK_THAT(why, !Catch::Contains("mirror"));
  CHECK((shell.center - c).norm() > 0.3 * r);
  // Seen from all around (the band behind every point of the whole sphere): not one-sided.
  gpis::gp::TrainingData around;
  around.dim = 3;
  const int n = 400;
  around.X.resize(3, 2 * n);
  around.y.resize(2 * n);
  for (int i = 0; i < n; ++i) {  // a Fibonacci sphere
    const double z = 1.0 - 2.0 * (i + 0.5) / n, rho = std::sqrt(1.0 - z * z), a = 2.399963229728653 * i;
    const Eigen::Vector3d u(rho * std::cos(a), rho * std::sin(a), z);
    around.X.col(i) = c + r * u;
    around.X.col(n + i) = c + (r - 0.01) * u;
    around.y[i] = 0.0;
    around.y[n + i] = -0.01;
  }
  around.noise_var = Eigen::VectorXd::Constant(2 * n, 1e-6);
  const OneSidedView all = complete_one_sided_view(around);
  CHECK_FALSE(all.one_sided);
  CHECK(all.agreement < 0.1);
  CHECK(all.points.cols() == n);
  // A rod seen from around (radii 0.25, 0.1, 0.1, as the dumbbell's extent): its thin radii are as
  // seen, not raised to half the longest (which made the dumbbell's prior 1.6 times its balls).
  gpis::gp::TrainingData rod = around;
  const Eigen::Vector3d radii(0.25, 0.1, 0.1);
  for (int i = 0; i < 2 * n; ++i) rod.X.col(i) = c + (around.X.col(i) - c).cwiseProduct(radii / r);
  const gpis::gp::PriorMean seen_around = choose_prior_mean(rod, "auto", why);
  INFO(why);
  REQUIRE(seen_around.kind == gpis::gp::PriorMean::Kind::Ellipsoid);
  CHECK_THAT(why, Catch::Contains("seen from around, nothing mirrored, no radius raised"));
  CHECK(seen_around.radii.minCoeff() == Approx(0.1).epsilon(0.05));
  CHECK(seen_around.radii.maxCoeff() == Approx(0.25).epsilon(0.05));
}

TEST_CASE("fit_object: the sphere seen by one depth camera is hit by the default jaw", "[pipeline][object_fit][heavy]") {
  // The seen half alone gave an ellipsoid prior in front of the centre, and both lines missed
  // (P(miss) 0.9966); completed by symmetry, they hit.
  FitSettings fs;
  fs.views = 1;
  fs.threads = 1;
  const FittedObject fo = fit_object({"sphere", ""}, fs);
  CHECK_THAT(fo.prior_mean, Catch::Contains("their mirror images"));
  const auto spec = default_grasp(fo, 0.5);
  gpis::grasp::EvaluationOptions eo;
  const Eigen::Index T = gpis::grasp::points_per_line(spec, eo);
  for (const auto& line : spec.lines) {
    const auto e = gpis::grasp::evaluate_line(*fo.gp, spec.workspace, line, T, eo, true);
    CHECK(e.contact.p_miss < 1e-6);
  }
}

namespace {

// The exact first crossing of the object's SDF along a line: a march at 1e-3, then bisection.
double exact_contact(const std::string& object, const Eigen::VectorXd& a, const Eigen::VectorXd& unit, double length) {
  auto f = [&](double t) { return gpis::inputs::signed_distance(object, Eigen::MatrixXd(a + t * unit))[0]; };
  double lo = 0.0;
  for (double t = 1e-3; t <= length; t += 1e-3) {
    if (f(t) <= 0.0) {
      double hi = t;
      for (int it = 0; it < 50; ++it) {
        const double mid = 0.5 * (lo + hi);
        (f(mid) > 0.0 ? lo : hi) = mid;
      }
      return 0.5 * (lo + hi);
    }
    lo = t;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

TEST_CASE("fit_object: the sphere and the box seen by 4 depth cameras give contacts within 2 mm of the exact surface",
          "[pipeline][object_fit][heavy]") {
  for (const std::string object : {"sphere", "box"}) {
    INFO(object);
    FitSettings fs;
    fs.views = 4;
    fs.threads = 1;
    const FittedObject fo = fit_object({object, ""}, fs);
    CHECK_THAT(fo.observed_as, Catch::Contains("4 depth views"));
    CHECK_THAT(fo.prior_mean, Catch::Contains("ellipsoid of the"));
    CHECK(fo.observations_given > 10000);
    CHECK_THAT(fo.binning, Catch::Contains("auto: "));  // thousands per row: binned
    const auto spec = default_grasp(fo, 0.5);
    gpis::grasp::EvaluationOptions eo;
    const Eigen::Index T = gpis::grasp::points_per_line(spec, eo);
    for (const auto& line : spec.lines) {
      const auto e = gpis::grasp::evaluate_line(*fo.gp, spec.workspace, line, T, eo, true);
      REQUIRE(e.refinement.refined);
      CHECK(e.contact.p_miss < 1e-6);
      const Eigen::VectorXd unit = line.direction.normalized();
      const double t_true = exact_contact(object, e.line.a, unit, e.line.length);
      REQUIRE(std::isfinite(t_true));
      const double t_bar = (e.contact_parameters.mean - e.line.a).dot(unit);
      INFO("c̄ at t = " << t_bar << ", exact " << t_true << ", fine step " << e.refinement.fine_step);
      CHECK(std::abs(t_bar - t_true) <= 2e-3);
      CHECK(e.refinement.fine_step <= 1e-3 * (1.0 + 1e-9));
    }
    // A line beside the object (z = 0.95, above both): it misses.
    gpis::grasp::LineOfAction beside{Eigen::Vector3d(0.0, 0.5, 0.95), Eigen::Vector3d::UnitX()};
    const auto e = gpis::grasp::evaluate_line(*fo.gp, spec.workspace, beside, T, eo, true);
    CHECK(e.contact.p_miss > 1.0 - 1e-6);
  }
}

TEST_CASE("sample_neighbourhoods: the sample spreads over every row, not the first 256 x (n / 256)",
          "[pipeline][object_fit]") {
  // 400 rows on the x axis: the first 150 at 1 cm, the other 250 (from x = 10) at 10 cm. A sample
  // of the first 256 rows would see 150 at 1 cm and put the median spacing there.
  gpis::gp::TrainingData d;
  d.X = Eigen::MatrixXd::Zero(3, 400);
  d.y = Eigen::VectorXd::Zero(400);
  d.noise_var = Eigen::VectorXd::Constant(400, 1e-4);
  for (int i = 0; i < 400; ++i) d.X(0, i) = i < 150 ? 0.01 * i : 10.0 + 0.1 * (i - 150);
  const auto nb = sample_neighbourhoods(d, 0.15);
  CHECK(nb.spacing == Approx(0.1));
  // Within 0.15 of a row: up to 29 rows at 1 cm spacing, up to 3 at 10 cm; 3/8 and 5/8 of the
  // sample give a mean of about 12 (the first 256 rows: about 17).
  CHECK(nb.per_row == Approx(12.2).margin(1.5));
}

TEST_CASE("radius_holding: the radius within which the sampled rows hold the asked number on average",
          "[pipeline][object_fit][support]") {
  const ObjectData od = twice_scanned_sphere(500);  // 2000 rows
  for (const double per_row : {3.0, 37.0, 400.0, 2000.0}) {
    INFO(per_row);
    const double r = radius_holding(od.data, per_row);
    // The count is of distances < r, so just below r there are fewer, just above at least as many.
    CHECK(sample_neighbourhoods(od.data, r * (1.0 - 1e-9)).per_row < per_row);
    CHECK(sample_neighbourhoods(od.data, r * (1.0 + 1e-9)).per_row >= per_row);
  }
  CHECK(radius_holding(od.data, 1e9) <= 0.6 + 1e-12);  // at most the sphere's diameter: every row
  CHECK(radius_holding(gpis::gp::TrainingData{}, 10.0) == 0.0);
}

TEST_CASE("support_cap: in 3-D a measured number of observations per row whatever the workspace box, in 2-D the mean "
          "density in the workspace",
          "[pipeline][object_fit][support]") {
  for (const int m : {1500, 5000}) {  // 6000 rows: the per-row maximum; 20000 rows: the pair budget
    INFO(m);
    const ObjectData od = twice_scanned_sphere(m);
    const double n = 4.0 * m, per_row = std::min(kSupportPairs / n, kSupportMaxNeighbours);
    CHECK(per_row == (m == 1500 ? kSupportMaxNeighbours : 1000.0));
    gpis::grasp::Workspace cube{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, tight = od.workspace;
    const SupportCap a = support_cap(od.data, cube), b = support_cap(od.data, tight);
    CHECK(a.radius == b.radius);
    CHECK(a.radius == radius_holding(od.data, per_row));
    CHECK(sample_neighbourhoods(od.data, a.radius * (1.0 - 1e-9)).per_row < per_row);
    CHECK(sample_neighbourhoods(od.data, a.radius * (1.0 + 1e-9)).per_row >= per_row);
    CHECK_THAT(a.reason, Catch::Contains("observations per row = min(2e+07 / " + std::to_string(4 * m)));
  }
  // 2-D: kCompactNeighbours observations at the mean density, r = sqrt(k V / (n pi)).
  gpis::gp::TrainingData d;
  d.dim = 2;
  d.X = Eigen::MatrixXd::Random(2, 3000);
  d.y = Eigen::VectorXd::Zero(3000);
  d.noise_var = Eigen::VectorXd::Constant(3000, 1e-4);
  gpis::grasp::Workspace ws{Eigen::Vector2d(-1.0, -1.0), Eigen::Vector2d(2.0, 1.0)};
  CHECK(support_cap(d, ws).radius == Approx(std::sqrt(kCompactNeighbours * 6.0 / (3000.0 * M_PI))).epsilon(1e-14));
}

TEST_CASE("fit_object: in 3-D the support's cap does not depend on the workspace box", "[pipeline][object_fit][support]") {
  // The same observations with a bundled object's unit cube and with a CSV's box (the earlier rule,
  // the mean density in the workspace, gave a CSV a smaller support: c̄ 11 mm off on the dumbbell).
  const ObjectData given = twice_scanned_sphere(600);  // 2400 rows: sparse
  ObjectData cube = given, tight = given;
  cube.workspace = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()};
  FitSettings fs;
  fs.optimize = false;
  fs.threads = 1;
  const FittedObject a = fit_object(std::move(cube), fs), b = fit_object(std::move(tight), fs);
  REQUIRE(a.choice.solver == "sparse");
  CHECK(a.support_cap == b.support_cap);
  CHECK_THAT(a.support_cap, Catch::StartsWith("support capped at "));
  CHECK(a.gp->kernel().upper_bounds() == b.gp->kernel().upper_bounds());
  CHECK(a.gp->kernel().upper_bounds()[1] == Approx(std::log(radius_holding(given.data, kSupportMaxNeighbours))));
}

TEST_CASE("fit_object: overlapping scans are binned after the fit by the rule, the model kept",
          "[pipeline][object_fit][bins]") {
  // The twice-scanned sphere (1500 points per scan and band). Wendland C2 with support 0.2 fixed
  // (~700 observations per row).
  const int m = 1500;
  ObjectData od = twice_scanned_sphere(m);
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  FitSettings fs;
  fs.optimize = false;
  fs.solver.type = "sparse";
  fs.kernel = "wendland2";
  fs.prior_mean = "zero";
  auto k = gpis::gp::Kernel::Create("wendland2", 3);
  fs.initial_log_params = k->log_params();
  fs.initial_log_params[0] = std::log(0.05);
  fs.initial_log_params[1] = std::log(0.2 / k->scaled_support());
  const auto nb = sample_neighbourhoods(od.data, 0.2);
  CHECK(nb.per_row >= kBinNeighbours);
  CHECK(nb.spacing == Approx(0.01).epsilon(0.05));  // the band's point 1 cm below (the other scan's coincides)
  const FittedObject binned = fit_object(od, fs);
  INFO(binned.binning);
  CHECK_THAT(binned.binning, Catch::Contains("auto: ") && Catch::Contains("median spacing"));
  CHECK(binned.observations_given == 4 * m);
  // Cells of 1 cm merge the two scans' coincident points, and some neighbours.
  CHECK(binned.gp->data().num_values() <= 2 * m);
  CHECK(fit_report(binned)["fitted_observations"] == binned.gp->data().num_values());
  fs.bin = 0.0;
  const FittedObject all = fit_object(od, fs);
  CHECK(all.binning == "none (--bin 0)");
  REQUIRE(all.gp->data().num_values() == 4 * m);
  CHECK(binned.gp->log_params() == all.gp->log_params());
  // The job's requirement of the bins: near the surface, where the contacts are, they move the
  // posterior mean by less than a tenth of its standard deviation, and the deviation by < 10%.
  Eigen::MatrixXd Q(3, 60);
  for (int i = 0; i < 60; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / 60, r = std::sqrt(1.0 - z * z), phi = 1.1 * i;
    Q.col(i) = c + (0.28 + 0.04 * (i % 5) / 4.0) * Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
  }
  const auto a = all.gp->predict(Q), b = binned.gp->predict(Q);
  for (int i = 0; i < 60; ++i) {
    INFO("point " << i << ": mean " << a.mean[i] << " vs " << b.mean[i] << ", sd " << std::sqrt(a.variance[i]) << " vs "
                  << std::sqrt(b.variance[i]));
    CHECK(std::abs(a.mean[i] - b.mean[i]) <= 0.1 * std::sqrt(a.variance[i]));
    CHECK(std::abs(std::sqrt(b.variance[i] / a.variance[i]) - 1.0) <= 0.1);
  }
  // Below kBinNeighbours per row, the rule leaves the observations as they are.
  fs.bin = -1.0;
  fs.initial_log_params[1] = std::log(0.04 / k->scaled_support());
  const FittedObject sparse_enough = fit_object(od, fs);
  CHECK_THAT(sparse_enough.binning, Catch::Contains("observations per row in the support < 400"));
  CHECK(sparse_enough.gp->data().num_values() == 4 * m);
}

TEST_CASE("fit_object: above the row budget the rule merges before the fit, in the smallest cells that meet it",
          "[pipeline][object_fit][bins]") {
  const int m = 1500;  // 6000 values
  const ObjectData od = twice_scanned_sphere(m);
  const long budget = 2500;
  const BudgetBins bins = binning_to_budget(od.data, budget);
  INFO(bins.reason);
  CHECK_THAT(bins.reason, Catch::Contains("row budget: 6000 values > 2500") && Catch::Contains("median nearest-neighbour spacing"));
  REQUIRE(bins.data.num_values() > 0);
  CHECK(bins.data.num_values() <= budget);
  // The smallest side of the ladder spacing x 2^(k/8): one step finer leaves more than the budget.
  const double spacing = sample_neighbourhoods(od.data, 0.0).spacing;
  REQUIRE(spacing > 0.0);
  double side = spacing;
  while (gpis::gp::bin_observations(od.data, side).data.num_values() > budget) side *= std::exp2(1.0 / 8.0);
  CHECK(gpis::gp::bin_observations(od.data, side).data.num_values() == bins.data.num_values());
  // Within the budget, or none: nothing merged.
  CHECK(binning_to_budget(od.data, 6000).reason.empty());
  CHECK(binning_to_budget(od.data, 0).reason.empty());

  FitSettings fs;
  fs.optimize = false;
  fs.solver.type = "sparse";
  fs.kernel = "wendland2";
  fs.prior_mean = "max";
  fs.row_budget = budget;
  const FittedObject fo = fit_object(od, fs);
  INFO(fo.binning);
  CHECK(fo.binning == bins.reason);  // the support rule is not applied again
  CHECK(fo.observations_given == 4 * m);
  CHECK(fo.gp->data().num_values() == bins.data.num_values());
  CHECK(fit_report(fo)["fitted_observations"] == bins.data.num_values());
  // "max" becomes the constant largest value given, not the merged data's.
  CHECK(fo.gp->options().mean.kind == gpis::gp::PriorMean::Kind::Constant);
  CHECK(fo.gp->options().mean.value == od.data.y.maxCoeff());
  // --bin off, or a cell side given: no budget.
  fs.bin = 0.0;
  CHECK(fit_object(od, fs).gp->data().num_values() == 4 * m);
  fs.bin = -1.0;
  fs.row_budget = 0;
  CHECK(fit_object(od, fs).binning.find("row budget") == std::string::npos);
}
