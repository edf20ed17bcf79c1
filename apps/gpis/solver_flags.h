#pragma once
// The training back end and its settings, the same flags on every command that trains
// (fit, grasp, rank, contact): --solver dense|cg|sor|sod|sparse and the per-back-end knobs.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <string>

#include "gpis/error.h"
#include "gpis/solvers/solver.h"

namespace gpis::app {

struct SolverFlags {
  solvers::SolverOptions options;  // defaults: SolverOptions'
};

inline void add_solver_flags(CLI::App& sub, SolverFlags& f) {
  auto& o = f.options;
  std::string names;
  for (const auto& n : solvers::SolverNames()) names += (names.empty() ? "" : "|") + n;
  sub.add_option("--solver", o.type, "training back end: " + names + " (default dense)")->type_name("NAME");
  sub.add_option("--cg-tol", o.tolerance, "cg: relative residual tolerance (default 1e-8)")
      ->check(CLI::PositiveNumber)->type_name("TOL");
  sub.add_option("--max-iter", o.max_iterations, "cg: maximum iterations per solve (default 1000)")
      ->check(CLI::PositiveNumber)->type_name("N");
  sub.add_option("--preconditioner", o.preconditioner, "cg: none|jacobi|pivchol (default pivchol)")
      ->check(CLI::IsMember({"none", "jacobi", "pivchol"}))->type_name("NAME");
  sub.add_option("--preconditioner-rank", o.preconditioner_rank, "cg: rank k of the pivoted Cholesky (default 100)")
      ->check(CLI::NonNegativeNumber)->type_name("K");
  sub.add_option("--probes", o.probe_vectors, "cg: probe vectors of the log-det and trace estimates (default 16)")
      ->check(CLI::PositiveNumber)->type_name("N");
  sub.add_option("--inducing", o.inducing, "sor/sod: m, inducing points or active-set size (default 1000, at most n)")
      ->check(CLI::PositiveNumber)->type_name("M");
  sub.add_option("--selection", o.selection, "sor/sod: random|farthest|greedy inducing points (default farthest)")
      ->check(CLI::IsMember({"random", "farthest", "greedy"}))->type_name("RULE");
  sub.add_option("--sor-variance", o.variance, "sor: predictive variance sor|dtc|fitc (default dtc)")
      ->check(CLI::IsMember({"sor", "dtc", "fitc"}))->type_name("KIND");
}

// Usage error naming --solver for an unknown back end.
inline const solvers::SolverOptions& checked(const SolverFlags& f) {
  const auto names = solvers::SolverNames();
  if (std::find(names.begin(), names.end(), f.options.type) == names.end()) {
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    throw usage_error("--solver: unknown solver '" + f.options.type + "' (expected one of " + list + ")");
  }
  return f.options;
}

}  // namespace gpis::app
