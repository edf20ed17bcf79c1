#pragma once
// What the Lipschitz bound (paper Sec. VI.B) needs from the distributions of
// one line of action: the expected contact c_bar and its expected deviation
// ||Delta c|| = E||c - c_bar||, and the mean normal direction n_bar with
// ||Delta n|| = E||n - n_bar||. All are conditioned on contact (the finger
// touches); P(miss) is passed through so the caller can decide what a likely
// miss means for the grasp.
#include <Eigen/Core>

#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/normal_distribution.h"

namespace gpis::grasp {

struct ContactParameters {
  Eigen::VectorXd mean;      // c_bar = sum_k p_k gamma(t_k) / sum_k p_k
  double expected_deviation = 0.0;  // E||c - c_bar||
  double p_miss = 0.0;
};

// points: dim x T line points; probability: T weights (e.g. first-contact
// probabilities; normalised internally). Throws Usage on all-zero weights.
ContactParameters contact_parameters(const Eigen::MatrixXd& points, const Eigen::VectorXd& probability,
                                     double p_miss = 0.0);

struct NormalParameters {
  Eigen::VectorXd mean_direction;   // n_bar = E[n] / |E[n]|
  double mean_resultant_length = 0.0;  // |E[n]| (1: concentrated, 0: spread out)
  double expected_deviation = 0.0;  // E||n - n_bar||
};

// From the binned distribution: E[n] from the per-bin first moments (exact up
// to quadrature); E||n - n_bar|| with each bin's mass at its mean direction
// (error O(bin width^2) away from n_bar). Throws Numerical when E[n] = 0
// (no mean direction).
NormalParameters normal_parameters(const NormalDistribution& normals);

}  // namespace gpis::grasp
