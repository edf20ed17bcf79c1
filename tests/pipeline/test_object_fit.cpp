// fit_object's choice of back end and kernel (solver/kernel auto), its report, the sparse and dense
// back ends against each other on one compact kernel, and bad input refused before any work.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <set>
#include <fstream>
#include <string>

#include "gpis/error.h"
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
    CHECK(large.kernel == "wendland2");
    CHECK(large.reason.find("sparse") != std::string::npos);
    CHECK(choose_fit(100000, dim, "auto", "wendland4").kernel == "wendland4");
  }
  // An explicit back end is kept, and auto's kernel follows it.
  CHECK(choose_fit(10, 2, "sparse", "auto").kernel == "wendland2");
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
  // that agree to 1e-12 (the back ends' rounding, amplified by the optimiser) may differ by 1e-12 / h.
  CHECK(max_difference(dense["local_bound"]["gradient"], sparse["local_bound"]["gradient"], {}) <= 1e-6);
  CHECK(std::abs(dense["local_bound"]["linearised"].get<double>() - sparse["local_bound"]["linearised"].get<double>()) <= 1e-6);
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
