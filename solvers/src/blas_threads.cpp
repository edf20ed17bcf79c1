#include "gpis/solvers/blas_threads.h"

#include <omp.h>

#include "lapack.h"

namespace gpis::solvers {
int blas_threads() { return openblas_get_num_threads(); }
void set_blas_threads(int threads) { openblas_set_num_threads(threads); }
int openmp_threads() { return omp_get_max_threads(); }
void set_openmp_threads(int threads) { omp_set_num_threads(threads); }
}  // namespace gpis::solvers
