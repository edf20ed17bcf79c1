#pragma once
// The training back end and its settings, the same flags on every command that trains
// (fit, grasp, rank, contact): --solver dense|cg|sor|sod|sparse and the per-back-end knobs.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <string>

#include "gpis/error.h"
#include "gpis/pipeline/object_fit.h"
#include "gpis/solvers/solver.h"

namespace gpis::app {

struct SolverFlags {
  solvers::SolverOptions options;  // defaults: SolverOptions' (fit_object commands: type auto)
  std::string kernel = "auto";     // fit_object commands only (--kernel)
  std::string bin = "auto";        // fit_object commands only (--bin): auto, off or a cell side
  long row_budget = pipeline::kRowBudget;  // fit_object commands only (--row-budget; 0: none)
  bool fit_object = false;         // the command fits through pipeline::fit_object (auto allowed)
};

// "'X' is not WHAT" unless the value is a number > `above` (or >= `from` when inclusive).
inline CLI::Validator number_check(double bound, bool inclusive, const std::string& what) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        try {
          std::size_t used = 0;
          const double v = std::stod(text, &used);
          if (used == text.size() && (inclusive ? v >= bound : v > bound)) return {};
        } catch (const std::exception&) {
        }
        return "'" + text + "' is not " + what;
      },
      what);
}

// fit_object: the command fits through pipeline::fit_object, which takes --solver auto (its
// default) and --kernel.
inline void add_solver_flags(CLI::App& sub, SolverFlags& f, bool fit_object = false) {
  f.fit_object = fit_object;
  if (fit_object) f.options = pipeline::FitSettings::auto_solver();
  const auto positive = number_check(0, false, "a number > 0");
  const auto count = number_check(1, true, "an integer >= 1");
  const auto non_negative = number_check(0, true, "an integer >= 0");
  auto& o = f.options;
  std::string names;
  for (const auto& n : solvers::SolverNames()) names += (names.empty() ? "" : "|") + n;
  if (fit_object) {
    sub.add_option("--solver", o.type,
                   "training back end: auto|" + names + " (default auto: dense up to 2000 observations, "
                   "else sparse with a compact kernel)")->type_name("NAME");
    sub.add_option("--kernel", f.kernel,
                   "auto|se|matern32|matern52|thinplate|wendland2|wendland4 (default auto: se on dense, "
                   "wendland2 on sparse in 2-D, wendland4 in 3-D)")->type_name("NAME");
    sub.add_option("--bin", f.bin,
                   "merge the observations per cubic cell after the hyperparameters are fitted (inverse-variance "
                   "weights; the model kept): auto (when a compact kernel's support holds >= 400 observations per "
                   "row, cells of min(support / 8, 1.5 x the median nearest-neighbour spacing); above --row-budget "
                   "values, before the fit), off, or a cell side "
                   "(default auto)")->type_name("auto|off|SIDE");
    sub.add_option("--row-budget", f.row_budget,
                   "with --bin auto: more value observations than N are merged before the fit, in the smallest "
                   "cells that leave at most N (0: no budget; default " + std::to_string(pipeline::kRowBudget) + ")")
        ->check(non_negative)->type_name("N");
  } else {
    sub.add_option("--solver", o.type, "training back end: " + names + " (default dense)")->type_name("NAME");
  }
  sub.add_option("--cg-tol", o.tolerance, "cg: relative residual tolerance (default 1e-8)")
      ->check(positive)->type_name("TOL");
  sub.add_option("--max-iter", o.max_iterations, "cg: maximum iterations per solve (default 1000)")
      ->check(count)->type_name("N");
  sub.add_option("--preconditioner", o.preconditioner, "cg: none|jacobi|pivchol (default pivchol)")
      ->check(CLI::IsMember({"none", "jacobi", "pivchol"}))->type_name("NAME");
  sub.add_option("--preconditioner-rank", o.preconditioner_rank, "cg: rank k of the pivoted Cholesky (default 100)")
      ->check(non_negative)->type_name("K");
  sub.add_option("--probes", o.probe_vectors, "cg: probe vectors of the log-det and trace estimates (default 16)")
      ->check(count)->type_name("N");
  sub.add_option("--inducing", o.inducing, "sor/sod: m, inducing points or active-set size (default 1000, at most n)")
      ->check(count)->type_name("M");
  sub.add_option("--selection", o.selection, "sor/sod: random|farthest|greedy inducing points (default farthest)")
      ->check(CLI::IsMember({"random", "farthest", "greedy"}))->type_name("RULE");
  sub.add_option("--sor-variance", o.variance, "sor: predictive variance sor|dtc|fitc (default dtc)")
      ->check(CLI::IsMember({"sor", "dtc", "fitc"}))->type_name("KIND");
  sub.add_option("--ordering", o.ordering,
                 fit_object ? "sparse: fill-reducing ordering amd|metis|auto (default: metis when the fitted support holds "
                              ">= 1000 observations per row, else amd; auto: CHOLMOD's choice; see docs/benchmarks.md)"
                            : "sparse: fill-reducing ordering amd|metis|auto (default amd; see docs/benchmarks.md)")
      ->check(CLI::IsMember({"amd", "metis", "auto"}))->type_name("NAME");
}

// --views N: a bundled object seen by N simulated depth cameras around it (pipeline::FitSettings::views);
// grid_default: 0 (the grid) unless given, else pipeline::default_views.
inline void add_views_flag(CLI::App& sub, int& views, bool grid_default = false) {
  sub.add_option("--views", views,
                 std::string("see a bundled object with N simulated depth cameras around it (the default camera turned "
                             "about the vertical, 1 cm interior band behind each hit) instead of the occluded TSDF grid "
                             "(0: the grid; default ") +
                     (grid_default ? "0)" : "4 for a 3-D object unless --resolution is given, else 0)"))
      ->type_name("N");
}

// --prior-mean: pipeline::FitSettings::prior_mean.
inline void add_prior_mean_flag(CLI::App& sub, std::string& prior_mean) {
  sub.add_option("--prior-mean", prior_mean,
                 "the GP's prior mean: auto (an ellipsoid fitted to the surface points when at least 10% of the "
                 "values are 0, as depth views and clouds, which see no interior; else max), max (the largest "
                 "observed value: unobserved space is outside), ellipsoid, zero, or a number (default auto)")
      ->type_name("KIND");
}

// The fitting flags of the commands that fit a bundled object's rendering or a CSV through
// pipeline::fit_object (grasp, rank): the back end, --resolution, --views and --restarts.
inline void add_fit_object_flags(CLI::App& sub, SolverFlags& f, int& resolution, int& views, std::string& prior_mean,
                                 int& restarts) {
  add_solver_flags(sub, f, true);
  sub.add_option("--resolution", resolution,
                 "TSDF nodes per axis of a bundled object's rendering (default 25 in 2-D, 12 in 3-D; in 3-D giving it "
                 "renders the grid unless --views is given)")->type_name("N");
  add_views_flag(sub, views);
  add_prior_mean_flag(sub, prior_mean);
  sub.add_option("--restarts", restarts, "random optimiser starts besides the initial guess (default 1)");
}

// --bin and --row-budget into pipeline::FitSettings::bin (-1 auto, 0 off, else the side) and row_budget.
inline void apply_bin_flags(const SolverFlags& f, pipeline::FitSettings& fs) {
  fs.bin = pipeline::FitSettings::parse_bin(f.bin, "--bin");
  fs.row_budget = f.row_budget;
}

// Usage error naming --solver for an unknown back end.
inline const solvers::SolverOptions& checked(const SolverFlags& f) {
  if (f.fit_object) {
    pipeline::check_fit_names(f.options.type, f.kernel);  // before any work
    return f.options;
  }
  const auto names = solvers::SolverNames();
  if (std::find(names.begin(), names.end(), f.options.type) == names.end()) {
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    throw usage_error("--solver: unknown solver '" + f.options.type + "' (expected one of " + list + ")");
  }
  return f.options;
}

}  // namespace gpis::app
