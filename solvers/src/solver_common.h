#pragma once
// What the back ends' sources share (private to gpis_solvers): the Gaussian log likelihood,
// wall time since a start, and the "before a successful compute()" refusal.
#include <Eigen/Core>
#include <chrono>
#include <string>

#include "gpis/error.h"

namespace gpis::solvers::detail {

inline constexpr double kLog2Pi = 1.8378770664093454836;

// -1/2 r' A^{-1} r - 1/2 log det A - n/2 log(2 pi), from r_dot_alpha = r' A^{-1} r.
inline double gaussian_log_likelihood(double r_dot_alpha, double log_det, Eigen::Index n) {
  return -0.5 * r_dot_alpha - 0.5 * log_det - 0.5 * static_cast<double>(n) * kLog2Pi;
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// NumericalError "<back_end> back end: <what> before a successful compute()" unless ready.
inline void require_computed(bool ready, const char* back_end, const char* what) {
  if (!ready)
    throw numerical_error(std::string(back_end) + " back end: " + what + " before a successful compute()");
}

}  // namespace gpis::solvers::detail
