#include "gpis/solvers/blas_threads.h"

#include "lapack.h"

namespace gpis::solvers {
int blas_threads() { return openblas_get_num_threads(); }
void set_blas_threads(int threads) { openblas_set_num_threads(threads); }
}  // namespace gpis::solvers
