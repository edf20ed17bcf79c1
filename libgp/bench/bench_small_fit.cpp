// Small fits as an embedder calls them: build a GP on n points, fit at fixed hyperparameters,
// predict the mean and variance at 100 points; the median of 21 calls for each n. Run it twice,
// with the default threading and with OMP_NUM_THREADS=1, and compare (issue 19: a fit plus
// predict at n = 100 takes at most 1.5x the single-threaded time). Prints JSON.
// Usage: bench_small_fit [calls]
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <vector>

#include "bench_common.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/blas_threads.h"

using namespace gpis;

int main(int argc, char** argv) {
  const int calls = argc > 1 ? std::max(1, std::atoi(argv[1])) : 21;
  const char* omp_env = std::getenv("OMP_NUM_THREADS");
  nlohmann::json out{{"benchmark", "small_fit"},
                     {"calls", calls},
                     {"omp_num_threads_env", omp_env ? omp_env : "unset"},
                     {"omp_max_threads", omp_get_max_threads()},
                     {"blas_threads", solvers::blas_threads()},
                     {"note", "per call: GaussianProcess construction, fit at fixed hyperparameters, predict (mean, "
                              "variance) at 100 points; seconds"}};
  const Eigen::MatrixXd Q = bench::sphere_sdf(100, 2, 8).X;
  for (int n : {100, 625, 1000}) {
    const auto data = bench::sphere_sdf(n, 2, 7);
    std::vector<double> seconds;
    for (int c = 0; c < calls; ++c) {
      const auto start = std::chrono::steady_clock::now();
      gp::GaussianProcess gp(gp::Kernel::Create("se", 2), data);
      gp.fit();
      const auto p = gp.predict(Q);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (!std::isfinite(p.variance[0])) return 1;
      seconds.push_back(s);
    }
    std::vector<double> sorted = seconds;
    std::sort(sorted.begin(), sorted.end());
    out["results"].push_back({{"n", n},
                              {"median_s", sorted[sorted.size() / 2]},
                              {"min_s", sorted.front()},
                              {"max_s", sorted.back()},
                              {"seconds", seconds}});
  }
  std::cout << out.dump(2) << "\n";
}
