// A dense fit with a stop hook (what the Python module's fit() passes, so that Ctrl-C is seen)
// against the same fit without one, in the same run: the cost of the tiled factorisation that a
// hook turns on above DenseCholesky::kUntiledCholeskyMax, and the longest gap between two polls
// (the worst stop latency of the factorisation). Prints JSON.
// Usage: bench_cancellable_fit [max_n]
#include <nlohmann/json.hpp>
#include <algorithm>
#include <iostream>

#include "bench_common.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/dense_cholesky.h"

using namespace gpis;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  const int max_n = argc > 1 ? std::atoi(argv[1]) : 10000;
  nlohmann::json out;
  out["benchmark"] = "cancellable_fit";
  out["note"] = "3-D SE on sphere samples; best of 3 fits each way; max_poll_gap_s: the longest time between two "
                "polls of the hook (or from the call's start to the first poll, or from the last poll to the end)";
  out["untiled_max"] = solvers::DenseCholesky::kUntiledCholeskyMax;
  out["tile"] = solvers::DenseCholesky::kCholeskyTile;
  for (int n : {4000, 6000, 8000, 10000}) {
    if (n > max_n) continue;
    const auto data = bench::sphere_sdf(n, 3, 7);
    gp::GaussianProcess gp(gp::Kernel::Create("se", 3), data, gp::GpOptions{});
    const double plain_s = bench::best_seconds(3, [&] { gp.fit(); });
    int polls = 0;
    double max_gap = 0;
    Clock::time_point last;
    const std::function<bool()> hook = [&] {
      const auto now = Clock::now();
      max_gap = std::max(max_gap, std::chrono::duration<double>(now - last).count());
      last = now;
      ++polls;
      return false;
    };
    const double hooked_s = bench::best_seconds(3, [&] {
      polls = 0;
      last = Clock::now();
      gp.fit(hook);
      max_gap = std::max(max_gap, std::chrono::duration<double>(Clock::now() - last).count());
    });
    out["rows"].push_back({{"n", n},
                           {"fit_s", plain_s},
                           {"fit_with_hook_s", hooked_s},
                           {"hooked_over_plain", hooked_s / plain_s},
                           {"polls", polls},
                           {"max_poll_gap_s", max_gap}});
  }
  std::cout << out.dump(2) << "\n";
}
