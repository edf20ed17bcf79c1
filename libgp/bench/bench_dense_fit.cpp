// Dense back end: fit (kernel assembly + Cholesky + solve) and predict, against
// the LAPACK dpotrf reference on the same n, in the same run. Prints JSON.
// Usage: bench_dense_fit [max_n]
#include <nlohmann/json.hpp>
#include <iostream>

#include "bench_common.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/solver.h"

extern "C" void dpotrf_(const char*, const int*, double*, const int*, int*);

using namespace gpis;
using Eigen::MatrixXd;

int main(int argc, char** argv) {
  const int max_n = argc > 1 ? std::atoi(argv[1]) : 4000;
  nlohmann::json out;
  out["benchmark"] = "dense_fit";
  out["note"] = "best of 3; GFLOP/s counts n^3/3 flops for both the fit and dpotrf";
  for (int dim : {2, 3}) {
    for (int n : {500, 1000, 2000, 4000}) {
      if (n > max_n) continue;
      const auto data = bench::sphere_sdf(n, dim, 7);
      auto kernel = gp::Kernel::Create("se", dim);
      gp::GpOptions options;
      gp::GaussianProcess gp(std::move(kernel), data, options);
      const double fit_s = bench::best_seconds(3, [&] { gp.fit(); });
      // dpotrf alone on the same matrix (assembly excluded).
      MatrixXd K;
      gp.kernel().gram_symmetric(data.X, K, false);
      K.diagonal() += data.noise_var;
      // The work buffer is allocated once, so neither side pays page faults; the
      // copy into it is timed alone and subtracted.
      MatrixXd A(n, n);
      const double potrf_s = bench::best_seconds(3, [&] {
        A = K;
        int info = 0;
        dpotrf_("L", &n, A.data(), &n, &info);
      });
      const double copy_s = bench::best_seconds(3, [&] { A = K; });
      const double assembly_s = bench::best_seconds(3, [&] { gp.kernel().gram_symmetric(data.X, K, false); });
      const MatrixXd Q = bench::sphere_sdf(1000, dim, 8).X;
      const double predict_s = bench::best_seconds(3, [&] { volatile double v = gp.predict(Q).variance[0]; (void)v; });
      const double predict_grad_s = bench::best_seconds(3, [&] { volatile double v = gp.predict(Q, true).variance[0]; (void)v; });
      const double flops = std::pow(static_cast<double>(n), 3) / 3.0;
      const double potrf_net = std::max(potrf_s - copy_s, 1e-9);
      nlohmann::json row{{"dim", dim}, {"n", n}, {"fit_s", fit_s}, {"assembly_s", assembly_s},
                         {"dpotrf_s", potrf_net}, {"fit_gflops", flops / fit_s / 1e9},
                         {"dpotrf_gflops", flops / potrf_net / 1e9}, {"fit_over_dpotrf", potrf_net / fit_s},
                         {"predict_1000_s", predict_s}, {"predict_1000_with_gradient_s", predict_grad_s},
                         {"jitter", gp.summary().jitter}, {"peak_memory_mb", solvers::peak_memory_bytes() / 1048576.0}};
      out["results"].push_back(row);
      std::cerr << row.dump() << "\n";
    }
  }
  std::cout << out.dump(2) << "\n";
}
