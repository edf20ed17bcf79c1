#pragma once
// Internal to gpis_grasp: eq. 13, the distribution of the normal at first contact as the
// mixture of the line points' inward normal distributions weighted by the contact
// probabilities. Used by marginal_normal_distribution (normal_distribution.cpp) and
// first_contact_normal_distribution (first_contact_normals.cpp).
#include <Eigen/Core>
#include <exception>
#include <vector>

#include "gpis/error.h"
#include "gpis/grasp/normal_distribution.h"
#include "parallel_blocks.h"

namespace gpis::grasp::detail {

// sum_k w_k p(n | g_k) / (sum of the used w_k), w_k = weights(k) / sum(weights), over the points
// with w_k > 1e-12 and usable(k); a skipped point of weight > 0 counts in zero_weight_points (the
// skipped mass is renormalised away). gradient(k) is the Gaussian g_k. UsageError when every
// weight is zero; with require_used, NumericalError when no point is used.
template <class Usable, class Gradient>
NormalDistribution normal_mixture(const Eigen::VectorXd& weights, const DirectionBins& bins, Usable usable,
                                  Gradient gradient, bool require_used) {
  const double wsum = weights.sum();
  if (!(wsum > 0.0)) throw usage_error("normal distribution: all contact weights are zero (no contact)");
  NormalDistribution out;
  out.bins = bins;
  out.probability = Eigen::VectorXd::Zero(bins.size());
  out.bin_mean = Eigen::MatrixXd::Zero(bins.dim, bins.size());
  std::vector<Eigen::Index> points;
  for (Eigen::Index k = 0; k < weights.size(); ++k) {
    if (weights(k) / wsum <= 1e-12 || !usable(k)) {
      if (weights(k) > 0.0) ++out.zero_weight_points;
      continue;
    }
    points.push_back(k);
  }
  // Each point's quadrature on its own (on the cores in 3-D, where it is costly: the sphere's
  // bins), then summed in point order, so the result does not depend on the thread count.
  const auto n = static_cast<Eigen::Index>(points.size());
  std::vector<NormalDistribution> parts(points.size());
  std::vector<std::exception_ptr> failed(points.size());
  const int threads = bins.dim == 3 && n >= 4 ? resolve_threads(0, "normal distribution") : 1;
  for_blocks(n, 1, threads, [&](Eigen::Index, Eigen::Index i, Eigen::Index) {
    const auto u = static_cast<std::size_t>(i);
    try {
      parts[u] = inward_normal_distribution(gradient(points[u]), bins);
    } catch (...) {
      failed[u] = std::current_exception();
    }
  });
  double used = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (failed[i]) std::rethrow_exception(failed[i]);
    const double w = weights(points[i]) / wsum;
    const NormalDistribution& d = parts[i];
    out.probability += w * d.probability;  // eq. 13
    out.bin_mean += w * d.bin_mean;
    out.quadrature_total += w * d.quadrature_total;
    out.point_masses += d.point_masses;
    used += w;
  }
  if (require_used && !(used > 0.0)) throw numerical_error("normal distribution: no usable contact point");
  out.probability /= used;
  out.bin_mean /= used;
  out.quadrature_total /= used;
  return out;
}

}  // namespace gpis::grasp::detail
