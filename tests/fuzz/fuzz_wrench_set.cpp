// libFuzzer target: the Ferrari–Canny quality of an arbitrary wrench set
// (gpis::grasp::wrench_set_quality), by the expanding polytope with its Qhull fallback and by
// Qhull alone, and the expanding-polytope search by itself. The first byte picks the dimension
// (3..6); the rest are doubles, column by column. Non-finite sets, and sets whose norm
// overflows, must be refused with a gpis::Error; every other answer must be finite, and a
// quality > 0 must mean force closure.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include <Eigen/Core>

#include "gpis/error.h"
#include "gpis/grasp/expanding_polytope.h"
#include "gpis/grasp/ferrari_canny.h"

namespace {

void check(const gpis::grasp::QualityResult& q) {
  if (!std::isfinite(q.quality)) __builtin_trap();
  if (q.force_closure != (q.quality > 0.0)) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const int dim = 3 + data[0] % 4;
  const std::size_t count = (size - 1) / (sizeof(double) * static_cast<std::size_t>(dim));
  if (count == 0 || count > 200) return 0;
  Eigen::MatrixXd wrenches(dim, static_cast<Eigen::Index>(count));
  std::memcpy(wrenches.data(), data + 1, sizeof(double) * static_cast<std::size_t>(wrenches.size()));
  const auto expanded = gpis::grasp::expanding_polytope_min_offset(wrenches);
  if (expanded && !std::isfinite(expanded->min_offset)) __builtin_trap();
  for (auto method : {gpis::grasp::HullMethod::Expanding, gpis::grasp::HullMethod::Qhull}) {
    try {
      check(gpis::grasp::wrench_set_quality(wrenches, method));
    } catch (const gpis::Error&) {
      // Refused: only a non-finite set or one whose norm overflows.
      if (wrenches.allFinite() && std::isfinite(wrenches.colwise().stableNorm().maxCoeff())) __builtin_trap();
    }
  }
  return 0;
}
