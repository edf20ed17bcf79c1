#pragma once
// Distances between an analytic and an empirical distribution on the same bins
// (paper Sec. VII, Table I).
//
// Inputs are non-negative, finite weights on identical bins; each is
// normalised to sum 1 first (throws gpis::Error Usage when a sum is 0, sizes
// differ or a weight is negative / non-finite).
//  * kl(p, q)         = sum_b p_b log(p_b / q_b), plain KL. +inf when some
//                        p_b > 0 has q_b = 0 (reported, flagged; never NaN).
//  * paper_kl(p, q)   = 1/2 (KL(p||q) + KL(q||p)) summed only over bins where
//                        BOTH p_b > 0 and q_b > 0, with p and q normalised over
//                        all bins (not renormalised on the common bins). This is
//                        what the authors' MATLAB code computed for Table I; it
//                        ignores mass that one histogram puts where the other
//                        has none, so it can understate the difference.
//  * total_variation  = 1/2 sum_b |p_b - q_b|, in [0, 1].
#include <Eigen/Core>

namespace gpis::grasp {

struct Divergence {
  double kl_pq = 0.0;          // KL(p || q), may be +inf
  double kl_qp = 0.0;          // KL(q || p), may be +inf
  double paper_kl = 0.0;       // the paper's symmetrised KL over common support
  double total_variation = 0.0;
  int common_bins = 0;         // bins where both are > 0
  bool kl_pq_infinite = false;
  bool kl_qp_infinite = false;
};

double kl_divergence(const Eigen::VectorXd& p, const Eigen::VectorXd& q);
double paper_kl_divergence(const Eigen::VectorXd& p, const Eigen::VectorXd& q);
double total_variation(const Eigen::VectorXd& p, const Eigen::VectorXd& q);
Divergence compare_distributions(const Eigen::VectorXd& p, const Eigen::VectorXd& q);

}  // namespace gpis::grasp
