#pragma once
// Maximise the log marginal likelihood over the hyperparameters (Sec. III.B):
// the user's start plus random log-uniform starts inside the bounds, each run
// by an NLopt local gradient method (and optionally a global method first).
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gpis/gp/gaussian_process.h"

namespace gpis::gp {

struct OptimizerOptions {
  int restarts = 0;                 // random starts in addition to the initial guess
  std::uint64_t seed = 1;
  std::string local_algorithm = "LD_LBFGS";
  std::string global_algorithm;     // e.g. "GN_DIRECT_L"; empty = none
  int global_evaluations = 200;
  int max_evaluations = 500;        // per start, local phase
  double ftol_rel = 1e-10;
  double xtol_rel = 1e-8;
  int threads = 0;                  // parallel starts; 0 = hardware concurrency
  // Called after each start finishes (progress); may be empty.
  std::function<void(int done, int total)> progress;
  // Polled before every LML evaluation, from the worker threads (so it must be thread-safe);
  // may be empty. Once it returns true every start stops and optimize_hyperparameters throws
  // gpis::Cancelled, leaving gp as it was before the call.
  std::function<bool()> cancelled;
};

struct StartReport {
  Eigen::VectorXd initial;   // log space
  Eigen::VectorXd final;     // log space
  double lml = 0.0;          // at final; -inf when the start failed
  int evaluations = 0;
  int nlopt_result = 0;      // nlopt::result code
  std::string status;        // NLopt's name for it, or the failure
  bool ok = false;
};

struct OptimizationReport {
  std::vector<StartReport> starts;
  int best = -1;             // index into starts, -1 if every start failed
  double best_lml() const;
};

// Runs the starts, leaves gp at the best hyperparameters and fitted. Throws
// gpis::Error (Usage) on bad options or inverted bounds, and (Numerical) when
// every start fails; individual failures are reported in the starts. Throws
// gpis::Cancelled when options.cancelled says so (gp unchanged).
OptimizationReport optimize_hyperparameters(GaussianProcess& gp, const OptimizerOptions& options);

}  // namespace gpis::gp
