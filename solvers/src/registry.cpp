// The one place back ends are registered. A new back end adds one line here.
#include "gpis/solvers/conjugate_gradient.h"
#include "gpis/solvers/dense_cholesky.h"
#include "gpis/solvers/solver.h"
#include "gpis/solvers/sparse_cholmod.h"
#include "gpis/solvers/subset_of_regressors.h"

namespace gpis::solvers {

const std::vector<SolverRegistration>& Registry() {
  static const std::vector<SolverRegistration> registry{
      {"dense", "dense Cholesky through LAPACK dpotrf (exact, O(n^3))",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<DenseCholesky>(o); }},
      {"cg", "preconditioned conjugate gradient, stochastic LML (approximate, O(n^2) per iteration)",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<ConjugateGradient>(o); }},
      {"sor", "subset of regressors on m inducing points, eq. 8 (approximate, O(n m^2))",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<SubsetOfRegressors>(o); }},
      {"sod", "subset of data: exact GP on m active points (approximate, O(m^3))",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<SubsetOfData>(o); }},
      {"sparse", "compact (Wendland) kernel, CHOLMOD supernodal sparse Cholesky (exact, fill-dependent)",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<SparseCholmod>(o); }},
  };
  return registry;
}

}  // namespace gpis::solvers
