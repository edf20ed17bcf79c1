// The one place back ends are registered. A new back end adds one line here.
#include "gpis/solvers/dense_cholesky.h"
#include "gpis/solvers/solver.h"

namespace gpis::solvers {

const std::vector<SolverRegistration>& Registry() {
  static const std::vector<SolverRegistration> registry{
      {"dense", "dense Cholesky through LAPACK dpotrf (exact, O(n^3))",
       [](const SolverOptions& o) -> std::unique_ptr<Solver> { return std::make_unique<DenseCholesky>(o); }},
  };
  return registry;
}

}  // namespace gpis::solvers
