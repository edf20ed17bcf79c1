#include "gpis/grasp/divergence.h"

#include <cmath>
#include <limits>
#include <string>

#include "gpis/error.h"

namespace gpis::grasp {

namespace {
Eigen::VectorXd normalised(const Eigen::VectorXd& w, const char* name) {
  if (!w.allFinite() || (w.array() < 0.0).any())
    throw usage_error(std::string("divergence: ") + name + " has a negative or non-finite weight");
  const double s = w.sum();
  if (!(s > 0.0)) throw usage_error(std::string("divergence: ") + name + " has zero total mass");
  return w / s;
}
void check_sizes(const Eigen::VectorXd& p, const Eigen::VectorXd& q) {
  if (p.size() != q.size() || p.size() == 0)
    throw usage_error("divergence: the distributions must have the same non-zero number of bins (" +
                      std::to_string(p.size()) + " vs " + std::to_string(q.size()) + ")");
}
double kl_normalised(const Eigen::VectorXd& p, const Eigen::VectorXd& q, bool common_only) {
  double acc = 0.0;
  for (Eigen::Index b = 0; b < p.size(); ++b) {
    if (p(b) <= 0.0) continue;
    if (q(b) <= 0.0) {
      if (common_only) continue;
      return std::numeric_limits<double>::infinity();
    }
    acc += p(b) * std::log(p(b) / q(b));
  }
  return acc;
}
}  // namespace

double kl_divergence(const Eigen::VectorXd& p, const Eigen::VectorXd& q) {
  check_sizes(p, q);
  return kl_normalised(normalised(p, "p"), normalised(q, "q"), false);
}

double paper_kl_divergence(const Eigen::VectorXd& p, const Eigen::VectorXd& q) {
  check_sizes(p, q);
  const Eigen::VectorXd pn = normalised(p, "p"), qn = normalised(q, "q");
  return 0.5 * (kl_normalised(pn, qn, true) + kl_normalised(qn, pn, true));
}

double total_variation(const Eigen::VectorXd& p, const Eigen::VectorXd& q) {
  check_sizes(p, q);
  return 0.5 * (normalised(p, "p") - normalised(q, "q")).cwiseAbs().sum();
}

Divergence compare_distributions(const Eigen::VectorXd& p, const Eigen::VectorXd& q) {
  check_sizes(p, q);
  const Eigen::VectorXd pn = normalised(p, "p"), qn = normalised(q, "q");
  Divergence d;
  d.kl_pq = kl_normalised(pn, qn, false);
  d.kl_qp = kl_normalised(qn, pn, false);
  d.kl_pq_infinite = std::isinf(d.kl_pq);
  d.kl_qp_infinite = std::isinf(d.kl_qp);
  d.paper_kl = 0.5 * (kl_normalised(pn, qn, true) + kl_normalised(qn, pn, true));
  d.total_variation = 0.5 * (pn - qn).cwiseAbs().sum();
  d.common_bins = static_cast<int>(((pn.array() > 0.0) && (qn.array() > 0.0)).count());
  return d;
}

}  // namespace gpis::grasp
