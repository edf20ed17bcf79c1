// The one place back ends are registered. A new back end adds one line here.
#include "gpis/solvers/dense_cholesky.h"
#include "gpis/solvers/solver.h"
#include "gpis/solvers/sparse_cholmod.h"

namespace gpis::solvers {

const std::vector<SolverRegistration>& Registry() {
  static const std::vector<SolverRegistration> registry{
      {"dense", "dense Cholesky through LAPACK dpotrf (exact, O(n^3))",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<DenseCholesky>(o); }},
      {"sparse", "compact (Wendland) kernel, CHOLMOD supernodal sparse Cholesky (exact, fill-dependent)",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<SparseCholmod>(o); }},
  };
  return registry;
}

}  // namespace gpis::solvers
