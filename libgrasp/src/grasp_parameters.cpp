#include "gpis/grasp/grasp_parameters.h"

#include <cmath>

#include "gpis/error.h"

namespace gpis::grasp {

ContactParameters contact_parameters(const Eigen::MatrixXd& points, const Eigen::VectorXd& probability,
                                     double p_miss) {
  if (points.cols() != probability.size() || points.cols() == 0)
    throw usage_error("contact parameters: need one probability per line point");
  if (!probability.allFinite() || (probability.array() < 0.0).any())
    throw usage_error("contact parameters: probabilities must be finite and >= 0");
  const double total = probability.sum();
  if (!(total > 0.0)) throw usage_error("contact parameters: zero contact probability (certain miss)");
  const Eigen::VectorXd p = probability / total;
  ContactParameters out;
  out.p_miss = p_miss;
  out.mean = points * p;
  for (Eigen::Index k = 0; k < p.size(); ++k)
    out.expected_deviation += p(k) * (points.col(k) - out.mean).norm();
  return out;
}

NormalParameters normal_parameters(const NormalDistribution& normals) {
  const Eigen::VectorXd first = normals.bin_mean.rowwise().sum();
  const double len = first.norm();
  if (!(len > 1e-12)) throw numerical_error("normal parameters: E[n] = 0, no mean direction");
  NormalParameters out;
  out.mean_direction = first / len;
  out.mean_resultant_length = len;
  for (Eigen::Index b = 0; b < normals.probability.size(); ++b) {
    const double mass = normals.probability(b);
    if (!(mass > 0.0)) continue;
    Eigen::VectorXd dir = normals.bin_mean.col(b);
    const double n = dir.norm();
    dir = n > 0.0 ? Eigen::VectorXd(dir / n) : normals.bins.centre(b);
    out.expected_deviation += mass * (dir - out.mean_direction).norm();
  }
  return out;
}

}  // namespace gpis::grasp
