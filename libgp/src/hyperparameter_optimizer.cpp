#include "gpis/gp/hyperparameter_optimizer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <exception>
#include <mutex>
#include <nlopt.hpp>
#include <random>
#include <thread>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/solvers/blas_threads.h"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace gpis::gp {

using Eigen::VectorXd;

double OptimizationReport::best_lml() const {
  return best >= 0 ? starts[static_cast<size_t>(best)].lml : -std::numeric_limits<double>::infinity();
}

namespace {

const char* result_name(nlopt::result r) {
  switch (r) {
    case nlopt::FAILURE: return "FAILURE";
    case nlopt::INVALID_ARGS: return "INVALID_ARGS";
    case nlopt::OUT_OF_MEMORY: return "OUT_OF_MEMORY";
    case nlopt::ROUNDOFF_LIMITED: return "ROUNDOFF_LIMITED";
    case nlopt::FORCED_STOP: return "FORCED_STOP";
    case nlopt::SUCCESS: return "SUCCESS";
    case nlopt::STOPVAL_REACHED: return "STOPVAL_REACHED";
    case nlopt::FTOL_REACHED: return "FTOL_REACHED";
    case nlopt::XTOL_REACHED: return "XTOL_REACHED";
    case nlopt::MAXEVAL_REACHED: return "MAXEVAL_REACHED";
    case nlopt::MAXTIME_REACHED: return "MAXTIME_REACHED";
    default: return "UNKNOWN";
  }
}

nlopt::algorithm parse_algorithm(const std::string& name, const char* flag) {
  static const std::pair<const char*, nlopt::algorithm> known[] = {
      {"LD_LBFGS", nlopt::LD_LBFGS},       {"LD_MMA", nlopt::LD_MMA},
      {"LD_SLSQP", nlopt::LD_SLSQP},       {"LD_TNEWTON_PRECOND_RESTART", nlopt::LD_TNEWTON_PRECOND_RESTART},
      {"LD_VAR2", nlopt::LD_VAR2},         {"LN_BOBYQA", nlopt::LN_BOBYQA},
      {"LN_NELDERMEAD", nlopt::LN_NELDERMEAD}, {"GN_DIRECT_L", nlopt::GN_DIRECT_L},
      {"GN_CRS2_LM", nlopt::GN_CRS2_LM},   {"GN_ISRES", nlopt::GN_ISRES},
      {"GD_STOGO", nlopt::GD_STOGO},       {"GN_ESCH", nlopt::GN_ESCH},
  };
  for (const auto& [n, a] : known)
    if (name == n) return a;
  throw usage_error(std::string(flag) + ": unknown NLopt algorithm '" + name + "'");
}

// One objective evaluation: fit at theta, return the LML and its gradient.
struct Objective {
  GaussianProcess* gp = nullptr;
  const std::function<bool()>* cancelled = nullptr;
  int evaluations = 0;
  std::string failure;
  std::exception_ptr usage;  // a Usage error (bad settings, not a bad theta): rethrown after the start
  double best_lml = -std::numeric_limits<double>::infinity();
  std::vector<double> best_x;

  double operator()(const std::vector<double>& x, std::vector<double>& grad) {
    if (cancelled && *cancelled && (*cancelled)()) {
      failure = "cancelled";
      throw nlopt::forced_stop();
    }
    ++evaluations;
    const VectorXd theta = Eigen::Map<const VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
    try {
      gp->set_log_params(theta);
      gp->fit(cancelled ? *cancelled : std::function<bool()>{});
      const double lml = gp->log_marginal_likelihood();
      if (!grad.empty()) {
        const VectorXd g = gp->lml_gradient();
        for (size_t i = 0; i < grad.size(); ++i) grad[i] = g[static_cast<Eigen::Index>(i)];
      }
      if (!std::isfinite(lml)) throw numerical_error("log marginal likelihood is not finite");
      if (lml > best_lml) {
        best_lml = lml;
        best_x = x;
      }
      return lml;
    } catch (const Error& e) {
      failure = e.what();
      if (e.category() == ErrorCategory::Usage && !usage) usage = std::current_exception();
      throw nlopt::forced_stop();
    } catch (const Cancelled&) {  // the fit saw the stop request (the start then ends)
      failure = "cancelled";
      throw nlopt::forced_stop();
    }
  }
  static double call(const std::vector<double>& x, std::vector<double>& grad, void* self) {
    return (*static_cast<Objective*>(self))(x, grad);
  }
};

StartReport run_start(GaussianProcess& gp, const VectorXd& initial, const OptimizerOptions& options,
                      const VectorXd& lower, const VectorXd& upper) {
  StartReport report;
  report.initial = initial;
  const unsigned n = static_cast<unsigned>(initial.size());
  std::vector<double> lo(lower.data(), lower.data() + n), hi(upper.data(), upper.data() + n);
  std::vector<double> x(initial.data(), initial.data() + n);
  for (unsigned i = 0; i < n; ++i) x[i] = std::clamp(x[i], lo[i], hi[i]);
  Objective objective;
  objective.gp = &gp;
  objective.cancelled = &options.cancelled;
  nlopt::result result = nlopt::FAILURE;
  auto run = [&](nlopt::algorithm algorithm, int max_evaluations) {
    nlopt::opt opt(algorithm, n);
    opt.set_lower_bounds(lo);
    opt.set_upper_bounds(hi);
    opt.set_max_objective(Objective::call, &objective);
    opt.set_maxeval(max_evaluations);
    opt.set_ftol_rel(options.ftol_rel);
    opt.set_xtol_rel(options.xtol_rel);
    double f = 0;
    try {
      result = opt.optimize(x, f);
    } catch (const nlopt::forced_stop&) {
      result = nlopt::FORCED_STOP;
    } catch (const nlopt::roundoff_limited&) {
      result = nlopt::ROUNDOFF_LIMITED;  // normal near a flat optimum: keep the best point
    } catch (const std::invalid_argument& e) {
      result = nlopt::INVALID_ARGS;
      objective.failure = e.what();
    } catch (const std::bad_alloc&) {
      result = nlopt::OUT_OF_MEMORY;
    } catch (const std::runtime_error& e) {
      result = nlopt::FAILURE;
      objective.failure = e.what();
    }
  };
  if (!options.global_algorithm.empty()) {
    run(parse_algorithm(options.global_algorithm, "--global"), options.global_evaluations);
    if (!objective.best_x.empty()) x = objective.best_x;
  }
  run(parse_algorithm(options.local_algorithm, "--local"), options.max_evaluations);
  std::string polish;
  if (result == nlopt::FAILURE && !objective.best_x.empty()) {
    // NLopt's generic failure after a gradient method is almost always a line search
    // that the gradient did not support (e.g. a stochastic estimate from cg): polish
    // from the best point with a derivative-free method, which needs only values.
    x = objective.best_x;
    polish = std::string(" (LN_BOBYQA polish after ") + options.local_algorithm + ": " +
             (objective.failure.empty() ? "FAILURE" : objective.failure) + ")";
    objective.failure.clear();
    run(nlopt::LN_BOBYQA, options.max_evaluations);
  }
  if (objective.usage) std::rethrow_exception(objective.usage);  // no theta can fix it
  report.evaluations = objective.evaluations;
  report.nlopt_result = static_cast<int>(result);
  report.status = result_name(result) + polish;
  if (!objective.failure.empty()) report.status += std::string(": ") + objective.failure;
  if (!objective.best_x.empty()) {
    report.final = Eigen::Map<const VectorXd>(objective.best_x.data(), n);
    report.lml = objective.best_lml;
    report.ok = result > 0 || result == nlopt::ROUNDOFF_LIMITED || result == nlopt::FORCED_STOP;
    // A forced stop means a fit failed mid-run; the start still has its best point.
  } else {
    report.final = initial;
    report.lml = -std::numeric_limits<double>::infinity();
    report.ok = false;
  }
  return report;
}

}  // namespace

OptimizationReport optimize_hyperparameters(GaussianProcess& gp, const OptimizerOptions& options) {
  if (options.restarts < 0) throw usage_error("--restarts must be >= 0");
  if (options.max_evaluations < 1) throw usage_error("--max-evaluations must be >= 1");
  parse_algorithm(options.local_algorithm, "--local");
  if (!options.global_algorithm.empty()) parse_algorithm(options.global_algorithm, "--global");
  const VectorXd lower = gp.lower_bounds(), upper = gp.upper_bounds();
  const auto names = gp.param_names();
  for (Eigen::Index i = 0; i < lower.size(); ++i)
    if (!(lower[i] < upper[i]))
      throw usage_error("bounds of " + names[static_cast<size_t>(i)] + ": lower must be below upper");

  // Starts: the user's guess, then log-uniform draws inside the bounds (all drawn
  // up front from one seeded stream, so results do not depend on threading).
  std::vector<VectorXd> initial{gp.log_params()};
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int r = 0; r < options.restarts; ++r) {
    VectorXd t(lower.size());
    for (Eigen::Index i = 0; i < t.size(); ++i) t[i] = lower[i] + unit(rng) * (upper[i] - lower[i]);
    initial.push_back(t);
  }

  OptimizationReport report;
  report.starts.resize(initial.size());
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int workers = std::min<int>(options.threads > 0 ? options.threads : hw, static_cast<int>(initial.size()));
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  std::exception_ptr usage_failure;
  // With more than one start every start runs on one BLAS and one OpenMP thread,
  // whatever the worker count, so results are identical for any --threads.
  const bool serial_starts = initial.size() > 1;
  auto worker = [&](GaussianProcess& local) {
#ifdef _OPENMP
    if (serial_starts) omp_set_num_threads(1);  // this thread's kernel loops run serially
#endif
    for (size_t i; (i = next.fetch_add(1)) < initial.size();) {
      try {
        report.starts[i] = run_start(local, initial[i], options, lower, upper);
      } catch (...) {  // a Usage error: every start would fail the same way
        std::lock_guard<std::mutex> lock(progress_mutex);
        if (!usage_failure) usage_failure = std::current_exception();
        next = initial.size();
        return;
      }
      const int d = ++done;
      if (options.progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        options.progress(d, static_cast<int>(initial.size()));
      }
    }
  };
  {  // workers are always fresh threads, so the caller's OpenMP setting is untouched
    const solvers::BlasThreads blas(serial_starts ? 1 : 0);  // restored after the starts
    std::vector<std::unique_ptr<GaussianProcess>> copies;
    for (int w = 0; w < workers; ++w) copies.push_back(std::make_unique<GaussianProcess>(gp));
    std::vector<std::thread> pool;
    for (int w = 0; w < workers; ++w) pool.emplace_back(worker, std::ref(*copies[static_cast<size_t>(w)]));
    for (auto& t : pool) t.join();
  }
  if (usage_failure) std::rethrow_exception(usage_failure);
  if (options.cancelled && options.cancelled()) throw Cancelled("hyperparameter optimisation cancelled");

  for (size_t i = 0; i < report.starts.size(); ++i) {
    const auto& s = report.starts[i];
    if (std::isfinite(s.lml) && (report.best < 0 || s.lml > report.starts[static_cast<size_t>(report.best)].lml))
      report.best = static_cast<int>(i);
  }
  if (report.best < 0) {
    throw numerical_error("hyperparameter optimisation: every start failed (first: " + report.starts[0].status + ")");
  }
  gp.set_log_params(report.starts[static_cast<size_t>(report.best)].final);
  gp.fit();
  return report;
}

}  // namespace gpis::gp
