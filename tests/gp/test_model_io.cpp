// Model files: save -> load reproduces the hyperparameters exactly and the
// predictions to 1e-12; every malformed file is an Input error naming the file
// and the JSON key.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>  // header-only; used here to build malformed files
#include <random>
#include <sstream>
#include <string>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "expect_error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/gp/model_io.h"

namespace fs = std::filesystem;
using namespace gpis::gp;
using json = nlohmann::json;

using gpis::cli_test::scratch_root;
using gpis::test::error_of;

namespace {

fs::path test_dir() {
  static const fs::path dir = [] {
    fs::path d = scratch_root();
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

// Noisy samples of the signed distance to a circle of radius 1.5 (2-D), with
// per-point noise and, optionally, gradient observations on the circle.
TrainingData circle_data(bool with_gradients) {
  TrainingData d;
  d.dim = 2;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-2.5, 2.5), s(0.02, 0.1);
  const int n = 30;
  d.X.resize(2, n);
  d.y.resize(n);
  d.noise_var.resize(n);
  for (int j = 0; j < n; ++j) {
    d.X(0, j) = u(rng);
    d.X(1, j) = u(rng);
    d.y(j) = d.X.col(j).norm() - 1.5;
    const double sd = s(rng);
    d.noise_var(j) = sd * sd;
  }
  const int m = with_gradients ? 6 : 0;
  d.grad_X.resize(2, m);
  d.grad.resize(2, m);
  d.grad_noise_var = Eigen::VectorXd::Constant(m, 0.01);
  for (int a = 0; a < m; ++a) {
    const double t = 2.0 * M_PI * a / m;
    d.grad(0, a) = std::cos(t);
    d.grad(1, a) = std::sin(t);
    d.grad_X.col(a) = 1.5 * d.grad.col(a);
  }
  return d;
}

GaussianProcess make_gp(const std::string& kernel, bool learn_noise, bool with_gradients) {
  GpOptions options;
  options.learn_noise = learn_noise;
  options.mean.kind = PriorMean::Kind::Constant;
  options.mean.value = 0.75;
  auto k = Kernel::Create(kernel, 2, true);
  Eigen::VectorXd lower = k->lower_bounds(), upper = k->upper_bounds();
  lower(0) = -4.0;  // non-default bounds, to check they are stored
  upper(1) = 4.5;
  k->set_bounds(lower, upper);
  GaussianProcess gp(std::move(k), circle_data(with_gradients), options);
  Eigen::VectorXd theta = gp.log_params();
  for (Eigen::Index i = 0; i < theta.size(); ++i) theta(i) = 0.1 * static_cast<double>(i + 1) - 0.05;
  gp.set_log_params(theta);
  gp.fit();
  return gp;
}

Points query_points() {
  Points Q(2, 12);
  for (int t = 0; t < 12; ++t) {
    Q(0, t) = -3.0 + 0.5 * t;
    Q(1, t) = 0.3 * t - 1.0;
  }
  return Q;
}

// |a - b| <= 1e-12 * max(1, |b|) entrywise.
bool close(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    const double x = a.data()[i], y = b.data()[i];
    if (!(std::abs(x - y) <= 1e-12 * std::max(1.0, std::abs(y)))) return false;
  }
  return true;
}

void check_same_model(const GaussianProcess& original, const GaussianProcess& loaded) {
  CHECK(loaded.kernel().name() == original.kernel().name());
  CHECK(loaded.kernel().ard() == original.kernel().ard());
  CHECK(loaded.log_params() == original.log_params());  // exact: doubles round-trip through JSON
  CHECK(loaded.lower_bounds() == original.lower_bounds());
  CHECK(loaded.upper_bounds() == original.upper_bounds());
  CHECK(loaded.param_names() == original.param_names());
  CHECK(loaded.prior_mean() == original.prior_mean());
  CHECK(loaded.noise_scale() == original.noise_scale());
  CHECK(loaded.options().learn_noise == original.options().learn_noise);
  CHECK(loaded.options().solver.type == original.options().solver.type);
  CHECK(loaded.data().X == original.data().X);
  CHECK(loaded.data().y == original.data().y);
  CHECK(loaded.data().noise_var == original.data().noise_var);
  CHECK(loaded.data().grad_X == original.data().grad_X);
  CHECK(loaded.data().grad == original.data().grad);
  CHECK(loaded.data().grad_noise_var == original.data().grad_noise_var);
  CHECK(loaded.log_marginal_likelihood() == Approx(original.log_marginal_likelihood()).epsilon(1e-12));

  const Points Q = query_points();
  const Prediction a = original.predict(Q, true), b = loaded.predict(Q, true);
  CHECK(close(b.mean, a.mean));
  CHECK(close(b.variance, a.variance));
  CHECK(close(b.gradient, a.gradient));
  CHECK(close(b.gradient_cov, a.gradient_cov));
}

}  // namespace

TEST_CASE("model save -> load round trip", "[model_io]") {
  struct Variant {
    const char* kernel;
    bool learn_noise, gradients;
  };
  for (const Variant v : {Variant{"se", false, false}, Variant{"matern52", true, true}, Variant{"wendland2", false, true}}) {
    INFO(v.kernel << " learn_noise=" << v.learn_noise << " gradients=" << v.gradients);
    const GaussianProcess gp = make_gp(v.kernel, v.learn_noise, v.gradients);
    const std::string path = (test_dir() / (std::string(v.kernel) + ".json")).string();
    save_model(path, gp);
    CHECK_FALSE(fs::exists(path + ".tmp." + std::to_string(::getpid())));

    std::vector<std::string> warnings;
    const GaussianProcess loaded = load_model(path, &warnings);
    CHECK(warnings.empty());
    check_same_model(gp, loaded);

    const LoadedModel full = load_model_file(path);
    CHECK(full.stored_lml == gp.log_marginal_likelihood());
    CHECK(full.lml == Approx(full.stored_lml).epsilon(1e-12));
    CHECK_FALSE(full.report.has_value());
    check_same_model(gp, *full.gp);

    // Saving the loaded model gives the same file, but for the fit time.
    json first = json::parse(model_to_json(gp)), second = json::parse(model_to_json(loaded));
    first["fit"].erase("seconds");
    second["fit"].erase("seconds");
    CHECK(first == second);
  }
}

TEST_CASE("the optimiser's report is stored and reloaded", "[model_io]") {
  GaussianProcess gp = make_gp("se", false, false);
  OptimizerOptions options;
  options.restarts = 2;
  options.seed = 3;
  options.max_evaluations = 40;
  const OptimizationReport report = optimize_hyperparameters(gp, options);
  const std::string path = (test_dir() / "optimized.json").string();
  save_model(path, gp, &report);
  const LoadedModel loaded = load_model_file(path);
  REQUIRE(loaded.report.has_value());
  const OptimizationReport& r = *loaded.report;
  CHECK(r.best == report.best);
  REQUIRE(r.starts.size() == report.starts.size());
  for (std::size_t i = 0; i < r.starts.size(); ++i) {
    CHECK(r.starts[i].initial == report.starts[i].initial);
    CHECK(r.starts[i].final == report.starts[i].final);
    CHECK((r.starts[i].lml == report.starts[i].lml || (!std::isfinite(report.starts[i].lml) && r.starts[i].lml < 0)));
    CHECK(r.starts[i].evaluations == report.starts[i].evaluations);
    CHECK(r.starts[i].nlopt_result == report.starts[i].nlopt_result);
    CHECK(r.starts[i].status == report.starts[i].status);
    CHECK(r.starts[i].ok == report.starts[i].ok);
  }
  check_same_model(gp, *loaded.gp);
}

TEST_CASE("malformed model files are Input errors naming the file and key", "[model_io]") {
  const GaussianProcess gp = make_gp("se", true, true);
  const json good = json::parse(model_to_json(gp));

  struct Case {
    std::string name;
    std::function<void(json&)> edit;
    std::string key;  // expected in the message as "key '<key>'"
  };
  const std::vector<Case> cases = {
      {"format", [](json& j) { j["format"] = "something-else"; }, "format"},
      {"version", [](json& j) { j["version"] = 99; }, "version"},
      {"dim_type", [](json& j) { j["dim"] = "two"; }, "dim"},
      {"dim_value", [](json& j) { j["dim"] = 5; }, "dim"},
      {"no_kernel", [](json& j) { j.erase("kernel"); }, "kernel"},
      {"kernel_name", [](json& j) { j["kernel"]["name"] = "nope"; }, "kernel.name"},
      {"ard_type", [](json& j) { j["kernel"]["ard"] = 1; }, "kernel.ard"},
      {"params_missing", [](json& j) { j["kernel"].erase("log_params"); }, "kernel.log_params"},
      {"params_length", [](json& j) { j["kernel"]["log_params"].push_back(0.0); }, "kernel.log_params"},
      {"params_entry", [](json& j) { j["kernel"]["log_params"][1] = "x"; }, "kernel.log_params[1]"},
      {"bounds_inverted", [](json& j) { j["kernel"]["lower_bounds"][0] = 10.0; }, "kernel.lower_bounds"},
      {"mean_kind", [](json& j) { j["prior_mean"]["kind"] = "median"; }, "prior_mean.kind"},
      {"noise_learn", [](json& j) { j["noise"]["learn"] = "yes"; }, "noise.learn"},
      {"solver_type", [](json& j) { j["solver"]["type"] = "quantum"; }, "solver.type"},
      {"data_n", [](json& j) { j["data"]["n"] = 31; }, "data.X"},
      {"data_point", [](json& j) { j["data"]["X"][4] = json::array({1.0}); }, "data.X[4]"},
      {"data_value", [](json& j) { j["data"]["y"][3] = nullptr; }, "data.y[3]"},
      {"data_noise", [](json& j) { j["data"]["noise_var"][2] = -1.0; }, "data"},
      {"grad_count", [](json& j) { j["data"]["grad"].erase(0); }, "data.grad"},
      {"no_lml", [](json& j) { j["fit"].erase("lml"); }, "fit.lml"},
      {"optimizer_type", [](json& j) { j["optimizer"] = json{{"best", 0}, {"starts", 3}}; }, "optimizer.starts"},
      {"optimizer_best", [](json& j) { j["optimizer"] = json{{"best", 2}, {"starts", json::array()}}; }, "optimizer.best"},
      {"top_level", [](json& j) { j = json::array({1, 2}); }, "(top level)"},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    json bad = good;
    c.edit(bad);
    const std::string path = (test_dir() / ("bad_" + c.name + ".json")).string();
    std::ofstream(path) << bad.dump();
    const gpis::Error e = error_of([&] { load_model(path); });
    const std::string message = e.what();
    INFO(message);
    CHECK(e.category() == gpis::ErrorCategory::Input);
    CHECK(message.rfind(path + ": key '" + c.key + "'", 0) == 0);
    CHECK(message.find('\n') == std::string::npos);
  }

  // Not JSON at all, and no file.
  const std::string garbage = (test_dir() / "garbage.json").string();
  std::ofstream(garbage) << "{\"format\": \"gpis-model\",";
  const gpis::Error not_json = error_of([&] { load_model(garbage); });
  CHECK(not_json.category() == gpis::ErrorCategory::Input);
  CHECK(std::string(not_json.what()).rfind(garbage + ": not valid JSON", 0) == 0);
  const std::string missing = (test_dir() / "missing.json").string();
  const gpis::Error no_file = error_of([&] { load_model(missing); });
  CHECK(no_file.category() == gpis::ErrorCategory::Input);
  CHECK(std::string(no_file.what()).rfind(missing + ": cannot open", 0) == 0);
}

TEST_CASE("an edited LML loads with a warning", "[model_io]") {
  const GaussianProcess gp = make_gp("se", false, false);
  json j = json::parse(model_to_json(gp));
  const double lml = j["fit"]["lml"].get<double>();
  j["fit"]["lml"] = lml + 1e-3 * std::max(1.0, std::abs(lml));  // far above the 1e-6 relative threshold
  const std::string path = (test_dir() / "edited_lml.json").string();
  std::ofstream(path) << j.dump();
  std::vector<std::string> warnings;
  const GaussianProcess loaded = load_model(path, &warnings);
  REQUIRE(warnings.size() == 1);
  CHECK(warnings[0].find("stored LML") != std::string::npos);
  check_same_model(gp, loaded);

  // A change below the threshold is not reported.
  j["fit"]["lml"] = lml * (1 + 1e-9);
  std::ofstream(path) << j.dump();
  warnings.clear();
  load_model(path, &warnings);
  CHECK(warnings.empty());
}
