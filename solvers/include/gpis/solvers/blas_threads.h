#pragma once
// OpenBLAS' process-wide thread count. Callers that parallelise above BLAS (optimiser starts,
// batch workers) set it to 1 so that the threads do not multiply, and so that results do not
// depend on how many threads BLAS used.
namespace gpis::solvers {

int blas_threads();
void set_blas_threads(int threads);

// Sets the count for the lifetime of the object (threads > 0; 0 leaves it alone), then restores it.
class BlasThreads {
 public:
  explicit BlasThreads(int threads) {
    if (threads > 0) {
      saved_ = blas_threads();
      set_blas_threads(threads);
    }
  }
  ~BlasThreads() {
    if (saved_ > 0) set_blas_threads(saved_);
  }
  BlasThreads(const BlasThreads&) = delete;
  BlasThreads& operator=(const BlasThreads&) = delete;

 private:
  int saved_ = 0;
};

}  // namespace gpis::solvers
