// `gpis fit`: fit a GPIS to signed-distance observations and write a model file
// (schema: docs/cli.md). Hyperparameters are fixed at the initial guess, or
// chosen by maximising the log marginal likelihood (paper Sec. III.B, eq. 7)
// over several starts with --optimize.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "command.h"
#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/gp/kernel.h"
#include "gpis/gp/model_io.h"
#include "gpis/solvers/solver.h"
#include "solver_flags.h"

namespace {

using namespace gpis;
using namespace gpis::gp;

std::string join(const std::vector<std::string>& items, const char* sep = ", ") {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? sep : "") + items[i];
  return out;
}

double parse_double(const std::string& flag, const std::string& text, const std::string& expected) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v)) {
    throw usage_error(flag + ": '" + text + "' is not a number (expected " + expected + ")");
  }
  return v;
}

long parse_integer(const std::string& flag, const std::string& text, long min_value) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < min_value) {
    throw usage_error(flag + ": '" + text + "' is not an integer >= " + std::to_string(min_value) +
                      " (expected an integer >= " + std::to_string(min_value) + ")");
  }
  return v;
}

// A comma-separated list of log-space values: one per hyperparameter, or one for all.
Eigen::VectorXd parse_list(const std::string& flag, const std::string& text, const std::vector<std::string>& names) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) values.push_back(parse_double(flag, item, "log-space numbers separated by commas"));
  const auto p = static_cast<Eigen::Index>(names.size());
  if (values.size() == 1) return Eigen::VectorXd::Constant(p, values[0]);
  if (static_cast<Eigen::Index>(values.size()) != p) {
    throw usage_error(flag + ": " + std::to_string(values.size()) + " values (expected 1 or " + std::to_string(p) +
                      ", for " + join(names) + ")");
  }
  return Eigen::Map<Eigen::VectorXd>(values.data(), p);
}

struct NoiseChoice {
  CsvOptions::NoiseMeaning meaning = CsvOptions::NoiseMeaning::Variance;
  std::optional<double> fixed_std;
  bool learn = false;
};

// --noise: comma-separated tokens std | variance | fixed:S | learn.
NoiseChoice parse_noise(const std::string& text) {
  NoiseChoice choice;
  bool meaning_set = false;
  std::stringstream in(text);
  std::string token;
  while (std::getline(in, token, ',')) {
    if (token == "std" || token == "variance") {
      if (meaning_set) throw usage_error("--noise: '" + text + "' names the column's meaning twice (expected one of std or variance)");
      meaning_set = true;
      choice.meaning = token == "std" ? CsvOptions::NoiseMeaning::StandardDeviation : CsvOptions::NoiseMeaning::Variance;
    } else if (token.rfind("fixed:", 0) == 0) {
      const double s = parse_double("--noise", token.substr(6), "fixed:S with a standard deviation S > 0");
      if (!(s > 0.0)) {
        throw usage_error("--noise: fixed noise standard deviation " + token.substr(6) +
                          " is not positive (expected fixed:S with S > 0)");
      }
      choice.fixed_std = s;
    } else if (token == "learn") {
      choice.learn = true;
    } else {
      throw usage_error("--noise: unknown choice '" + token + "' (expected std, variance, fixed:S or learn)");
    }
  }
  if (meaning_set && choice.fixed_std) {
    throw usage_error("--noise: fixed:S replaces the noise column, so std/variance cannot be given with it");
  }
  return choice;
}

std::string format_vector(const Eigen::VectorXd& v) {
  std::ostringstream out;
  out.precision(6);
  for (Eigen::Index i = 0; i < v.size(); ++i) out << (i ? ", " : "") << v(i);
  return out.str();
}

struct FitArgs {
  std::string data, out, kernel = "se", noise = "variance", mean = "max", normals = "ignore";
  std::string normal_noise = "0.1", restarts = "0", seed = "1", lower, upper, init, global, jitter_max, threads = "0";
  bool optimize = false, isotropic = false, json = false;
  gpis::app::SolverFlags solver;
};

int run_fit(const FitArgs& a) {
  if (a.data.empty()) throw usage_error("--data is required (expected --data FILE, a CSV of observations)");
  if (a.out.empty()) throw usage_error("--out is required (expected --out MODEL, the model file to write)");

  // ---- flags that can be checked before reading anything
  const auto kernels = Kernel::Names();
  if (std::find(kernels.begin(), kernels.end(), a.kernel) == kernels.end()) {
    throw usage_error("--kernel: unknown kernel '" + a.kernel + "' (expected one of " + join(kernels) + ")");
  }
  const NoiseChoice noise = parse_noise(a.noise);
  GpOptions options;
  options.mean = PriorMean::Parse(a.mean, "--mean");
  options.learn_noise = noise.learn;
  options.solver = gpis::app::checked(a.solver);
  if (!a.jitter_max.empty()) {
    options.solver.jitter_max = parse_double("--jitter-max", a.jitter_max, "a relative jitter >= 0");
    if (options.solver.jitter_max < 0.0) throw usage_error("--jitter-max: negative (expected a relative jitter >= 0)");
  }
  CsvOptions csv;
  csv.noise_meaning = noise.meaning;
  csv.fixed_noise_std = noise.fixed_std;
  if (a.normals == "gradients") {
    csv.normals = CsvOptions::Normals::Gradients;
  } else if (a.normals != "ignore") {
    throw usage_error("--normals: unknown choice '" + a.normals + "' (expected ignore or gradients)");
  }
  csv.gradient_noise_std = parse_double("--normal-noise", a.normal_noise, "a standard deviation > 0");
  if (!(csv.gradient_noise_std > 0.0)) {
    throw usage_error("--normal-noise: " + a.normal_noise + " is not positive (expected a standard deviation > 0)");
  }
  OptimizerOptions opt;
  opt.restarts = static_cast<int>(parse_integer("--restarts", a.restarts, 0));
  opt.seed = static_cast<std::uint64_t>(parse_integer("--seed", a.seed, 0));
  opt.threads = static_cast<int>(parse_integer("--threads", a.threads, 0));
  opt.global_algorithm = a.global;

  // ---- data and model
  TrainingData data = read_training_csv(a.data, csv);
  std::unique_ptr<Kernel> kernel = Kernel::Create(a.kernel, data.dim, !a.isotropic);
  std::vector<std::string> names = kernel->param_names();
  if (noise.learn) names.push_back("log_noise_scale");
  const auto kp = kernel->num_params();
  if (!a.lower.empty() || !a.upper.empty()) {
    Eigen::VectorXd lower(static_cast<Eigen::Index>(names.size())), upper(lower.size());
    lower << kernel->lower_bounds(), Eigen::VectorXd::Constant(lower.size() - kp, options.noise_scale_lower);
    upper << kernel->upper_bounds(), Eigen::VectorXd::Constant(upper.size() - kp, options.noise_scale_upper);
    if (!a.lower.empty()) lower = parse_list("--lower", a.lower, names);
    if (!a.upper.empty()) upper = parse_list("--upper", a.upper, names);
    for (Eigen::Index i = 0; i < lower.size(); ++i) {
      if (!(lower(i) < upper(i))) {
        std::ostringstream msg;
        msg << "--lower/--upper: the bounds of " << names[static_cast<std::size_t>(i)] << " are inverted, lower "
            << lower(i) << " >= upper " << upper(i) << " (expected lower < upper, in log space)";
        throw usage_error(msg.str());
      }
    }
    kernel->set_bounds(lower.head(kp), upper.head(kp));
    if (noise.learn) {
      options.noise_scale_lower = lower(kp);
      options.noise_scale_upper = upper(kp);
    }
  }
  // Initial guess: --init, else the library's default moved into the bounds.
  const auto p = static_cast<Eigen::Index>(names.size());
  Eigen::VectorXd lo(p), hi(p), theta0(p);
  lo << kernel->lower_bounds(), Eigen::VectorXd::Constant(p - kp, options.noise_scale_lower);
  hi << kernel->upper_bounds(), Eigen::VectorXd::Constant(p - kp, options.noise_scale_upper);
  theta0 << kernel->log_params(), Eigen::VectorXd::Zero(p - kp);
  if (a.init.empty()) {
    theta0 = theta0.cwiseMax(lo).cwiseMin(hi);
  } else {
    theta0 = parse_list("--init", a.init, names);
    for (Eigen::Index i = 0; i < theta0.size(); ++i) {
      if (theta0(i) < lo(i) || theta0(i) > hi(i)) {
        std::ostringstream msg;
        msg << "--init: " << names[static_cast<std::size_t>(i)] << " = " << theta0(i) << " is outside its bounds ["
            << lo(i) << ", " << hi(i) << "] (expected a value within --lower/--upper)";
        throw usage_error(msg.str());
      }
    }
  }

  const auto start = std::chrono::steady_clock::now();
  GaussianProcess gp(std::move(kernel), std::move(data), options);
  gp.set_log_params(theta0);
  std::optional<OptimizationReport> report;
  const bool show_progress = a.optimize && ::isatty(STDERR_FILENO);
  try {
    if (a.optimize) {
      if (show_progress) {
        opt.progress = [](int done, int total) {
          std::fprintf(stderr, "\rgpis fit: optimising hyperparameters, %d/%d starts done", done, total);
          std::fflush(stderr);
        };
      }
      report = optimize_hyperparameters(gp, opt);
      if (show_progress) std::fprintf(stderr, "\n");
    } else {
      gp.fit();
    }
  } catch (const Error& e) {
    if (show_progress) std::fprintf(stderr, "\n");
    if (e.category() == ErrorCategory::Numerical) throw Error(e.category(), located(a.data, 0, e.what()));
    throw;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double lml = gp.log_marginal_likelihood();
  const solvers::Summary& summary = gp.summary();

  save_model(a.out, gp, report ? &*report : nullptr);

  // ---- report
  const Eigen::VectorXd theta = gp.log_params();
  if (a.json) {
    nlohmann::json j;
    j["command"] = "fit";
    j["data"] = a.data;
    j["model"] = a.out;
    j["dim"] = gp.data().dim;
    j["n"] = gp.data().num_values();
    j["m"] = gp.data().num_gradients();
    j["kernel"] = gp.kernel().name();
    j["ard"] = gp.kernel().ard();
    j["solver"] = gp.solver().name();
    j["prior_mean"] = gp.prior_mean();
    j["param_names"] = gp.param_names();
    j["log_params"] = std::vector<double>(theta.data(), theta.data() + theta.size());
    j["lml"] = lml;
    j["seconds"] = seconds;
    j["termination"] = solvers::to_string(summary.termination);
    j["message"] = summary.message;
    j["jitter"] = summary.jitter;
    j["jitter_attempts"] = summary.jitter_attempts;
    j["optimizer"] = nlohmann::json::parse(optimizer_report_json(report ? &*report : nullptr));
    std::cout << j.dump(1) << "\n";
  } else {
    std::cout << "gpis fit: " << gp.data().num_values() << " values, " << gp.data().num_gradients()
              << " gradient observations, " << gp.data().dim << "-D, from " << a.data << "\n";
    std::cout << "  kernel " << gp.kernel().name() << (gp.kernel().ard() ? " (ARD)" : " (isotropic)") << ", solver "
              << gp.solver().name() << ", prior mean " << gp.prior_mean() << ", noise "
              << (noise.fixed_std ? "fixed" : "from the file") << (noise.learn ? ", scale learned" : "") << "\n";
    const auto param_names = gp.param_names();
    std::cout << "  theta (log):";
    for (std::size_t i = 0; i < param_names.size(); ++i) {
      std::cout << (i ? ", " : " ") << param_names[i] << " = " << theta(static_cast<Eigen::Index>(i));
    }
    std::cout << "\n  theta:      ";
    for (std::size_t i = 0; i < param_names.size(); ++i) {
      const std::string& nm = param_names[i];
      std::cout << (i ? ", " : " ") << (nm.rfind("log_", 0) == 0 ? nm.substr(4) : nm) << " = "
                << std::exp(theta(static_cast<Eigen::Index>(i)));
    }
    std::cout << "\n  log marginal likelihood " << lml << ", " << seconds << " s, "
              << solvers::to_string(summary.termination) << ", jitter " << summary.jitter << " ("
              << summary.jitter_attempts << " escalation steps)\n";
    if (report) {
      for (std::size_t i = 0; i < report->starts.size(); ++i) {
        const StartReport& s = report->starts[i];
        std::cout << "  start " << i << (static_cast<int>(i) == report->best ? " (best)" : "") << ": lml " << s.lml
                  << ", " << s.evaluations << " evaluations, " << s.status << ", theta [" << format_vector(s.final)
                  << "]\n";
      }
    }
    std::cout << "  wrote " << a.out << "\n";
  }
  if (summary.jitter > 0.0) {
    std::cerr << "gpis: warning: the covariance needed jitter " << summary.jitter << " on its diagonal ("
              << summary.jitter_attempts << " escalation steps): " << summary.message << "\n";
  }
  return 0;
}

const gpis::app::CommandRegistration fit_registration{
    "fit", "Fit a GPIS to signed-distance observations (CSV) and write a model file",
    [](CLI::App& sub) -> gpis::app::Action {
      auto a = std::make_shared<FitArgs>();
      sub.footer(
          "Input CSV: a header naming x,y[,z], one of f|sdf|tsdf|value, optionally noise and nx,ny[,nz].\n"
          "Hyperparameters are in log space; see the parameter names in the output. Schema: docs/cli.md.");
      sub.add_option("--data", a->data, "CSV of observations (required)")->type_name("FILE");
      sub.add_option("--out", a->out, "model file to write, JSON (required; written atomically)")->type_name("MODEL");
      sub.add_option("--kernel", a->kernel, "se|matern32|matern52|thinplate|wendland2|wendland4 (default se)")
          ->type_name("NAME");
      sub.add_flag("--isotropic", a->isotropic, "one shared length scale instead of one per dimension (ARD)");
      gpis::app::add_solver_flags(sub, a->solver);
      sub.add_option("--noise", a->noise,
                     "noise model, comma-separated: std|variance (what the noise column holds; default variance),\n"
                     "fixed:S (ignore the column, every value has standard deviation S), learn (learn one scale s,\n"
                     "noise variance s^2 * sigma_i^2)")
          ->type_name("SPEC");
      sub.add_option("--mean", a->mean, "prior mean: max (largest observed value, default), zero, or a number")
          ->type_name("max|zero|VALUE");
      sub.add_option("--normals", a->normals, "ignore (default) or gradients: use nx,ny[,nz] as gradient observations")
          ->type_name("ignore|gradients");
      sub.add_option("--normal-noise", a->normal_noise, "standard deviation of each gradient component (default 0.1)")
          ->type_name("S");
      sub.add_option("--init", a->init, "initial log hyperparameters: one value, or one per parameter, comma-separated")
          ->type_name("LIST");
      sub.add_option("--lower", a->lower, "lower bounds of the log hyperparameters (one value or one per parameter)")
          ->type_name("LIST");
      sub.add_option("--upper", a->upper, "upper bounds of the log hyperparameters (one value or one per parameter)")
          ->type_name("LIST");
      sub.add_flag("--optimize", a->optimize, "maximise the log marginal likelihood over the hyperparameters");
      sub.add_option("--restarts", a->restarts, "random log-uniform starts in addition to the initial guess (default 0)")
          ->type_name("N");
      sub.add_option("--seed", a->seed, "seed of the random starts (default 1)")->type_name("S");
      sub.add_option("--global", a->global, "NLopt global algorithm run before each local start, e.g. GN_DIRECT_L")
          ->type_name("ALG");
      sub.add_option("--threads", a->threads, "parallel optimiser starts (default 0 = all cores)")->type_name("N");
      sub.add_option("--jitter-max", a->jitter_max,
                     "largest relative diagonal jitter the solver may add (default 1e-6; 0 = none)")
          ->type_name("EPS");
      sub.add_flag("--json", a->json, "print the summary as JSON instead of text");
      return [a]() { return run_fit(*a); };
    }};

}  // namespace
