#pragma once
// OpenBLAS' process-wide thread count. Callers that parallelise above BLAS (optimiser starts,
// batch workers) set it to 1 so that the threads do not multiply, and so that results do not
// depend on how many threads BLAS used.
namespace gpis::solvers {

int blas_threads();
void set_blas_threads(int threads);
int openmp_threads();  // the calling thread's OpenMP team size (omp_get_max_threads)
void set_openmp_threads(int threads);

// A thread count set for the lifetime of the object (threads > 0; 0 leaves it alone), then
// restored: BLAS' process-wide one (BlasThreads) or the calling thread's OpenMP one (OpenMpThreads).
template <int (*Get)(), void (*Set)(int)>
class ScopedThreads {
 public:
  explicit ScopedThreads(int threads) {
    if (threads > 0) {
      saved_ = Get();
      Set(threads);
    }
  }
  ~ScopedThreads() {
    if (saved_ > 0) Set(saved_);
  }
  ScopedThreads(const ScopedThreads&) = delete;
  ScopedThreads& operator=(const ScopedThreads&) = delete;

 private:
  int saved_ = 0;
};
using BlasThreads = ScopedThreads<blas_threads, set_blas_threads>;
using OpenMpThreads = ScopedThreads<openmp_threads, set_openmp_threads>;


}  // namespace gpis::solvers
