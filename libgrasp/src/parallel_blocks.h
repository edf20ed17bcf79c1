#pragma once
// Internal to gpis_grasp: independent blocks of work on a few std::threads.
// Used by the Monte Carlo sampler (blocks of samples, monte_carlo.cpp) and the
// conditional line pass (random lattice shifts, conditional_line_pass.h). Each
// block owns its output, so the result never depends on the thread count.
#include <Eigen/Core>
#include <omp.h>
#include <algorithm>
#include <string>
#include <thread>
#include <vector>

#include "gpis/error.h"

namespace gpis::grasp::detail {

// Runs body(block, first item, count) for every block of `chunk` items, on up to
// `threads` threads.
template <class Body>
void for_blocks(Eigen::Index items, Eigen::Index chunk, int threads, const Body& body) {
  const Eigen::Index blocks = (items + chunk - 1) / chunk;
  const int T = static_cast<int>(std::max<Eigen::Index>(1, std::min<Eigen::Index>(threads, blocks)));
  auto run = [&](int t) {
    for (Eigen::Index b = t; b < blocks; b += T) body(b, b * chunk, std::min(chunk, items - b * chunk));
  };
  if (T == 1) {
    run(0);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(run, t);
  run(0);
  for (auto& th : pool) th.join();
}

// threads > 0 as given, 0: OpenMP's thread budget here (one per core, or 1 inside a worker that
// set omp_set_num_threads(1), as rank_candidates and batch workers do: no threads within threads);
// negative: a usage error naming `who`.
inline int resolve_threads(int threads, const char* who) {
  if (threads < 0) throw usage_error(std::string(who) + ": threads must be >= 0 (0: one per core)");
  if (threads > 0) return threads;
  return std::max(1, omp_get_max_threads());
}

}  // namespace gpis::grasp::detail
