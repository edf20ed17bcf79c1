// The Lipschitz bound (Sec. VI.A–B, D).
#include "gpis/grasp/lipschitz_bound.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace gpis::grasp {
namespace {

void check_positive(const char* what, double value) {
  if (!std::isfinite(value) || value <= 0.0)
    throw usage_error(std::string("lipschitz bound: ") + what + " must be finite and > 0 (got " +
                      std::to_string(value) + ")");
}

// The soft finger's torsion term s gamma |<b, n>| of the support function changes by at most
// s gamma |b| |n − n'| <= s gamma |Δn| (|b| <= 1), added to either form.
double contact_bound(double friction, double torsion, double normal_deviation, double contact_deviation,
                     double radius, double s, ContactBoundForm form) {
  const double normal_term = normal_deviation * (1.0 + s * radius);
  const double contact_term = s * contact_deviation;
  const double torsion_term = s * torsion * normal_deviation;
  return (form == ContactBoundForm::Derived ? (1.0 + friction) * (normal_term + contact_term)
                                            : (1.0 + friction) * normal_term + contact_term) +
         torsion_term;
}

}  // namespace

double lipschitz_constant(double friction, double radius, double torque_scale) {
  check_positive("friction", friction);
  check_positive("torque scale", torque_scale);
  if (!std::isfinite(radius) || radius < 0.0)
    throw usage_error("lipschitz bound: radius must be finite and >= 0 (got " +
                      std::to_string(radius) + ")");
  return (1.0 + friction) * std::max(1.0 + torque_scale * radius, torque_scale);
}

double grasp_radius(const Grasp& g) {
  g.validate();
  double radius = 0.0;
  for (const auto& c : g.contacts) radius = std::max(radius, (c - g.center_of_mass).norm());
  return radius;
}

double grasp_distance(const Grasp& g, const Grasp& other) {
  g.validate();
  other.validate();
  if (g.dim != other.dim || g.num_contacts() != other.num_contacts())
    throw usage_error("grasp distance: the grasps differ in dimension or number of contacts");
  double distance = 0.0;
  for (int i = 0; i < g.num_contacts(); ++i) {
    distance += ((g.contacts[i] - g.center_of_mass) -
                 (other.contacts[i] - other.center_of_mass)).norm();
    distance += (g.normals[i] - other.normals[i]).norm();
  }
  return distance;
}

std::vector<double> contact_bounds(const Grasp& expected,
                                   const std::vector<ContactDeviation>& deviations,
                                   double torque_scale, ContactBoundForm form) {
  expected.validate();
  check_positive("torque scale", torque_scale);
  if (static_cast<int>(deviations.size()) != expected.num_contacts())
    throw usage_error("lipschitz bound: " + std::to_string(deviations.size()) +
                      " deviations for " + std::to_string(expected.num_contacts()) + " contacts");
  std::vector<double> bounds;
  for (int i = 0; i < expected.num_contacts(); ++i) {
    const ContactDeviation& d = deviations[static_cast<std::size_t>(i)];
    if (!std::isfinite(d.contact) || !std::isfinite(d.normal) || d.contact < 0.0 || d.normal < 0.0)
      throw input_error("lipschitz bound: deviations of contact " + std::to_string(i) +
                        " must be finite and >= 0");
    const double radius = (expected.contacts[i] - expected.center_of_mass).norm();
    bounds.push_back(contact_bound(expected.friction, expected.torsion, d.normal, d.contact, radius, torque_scale, form));
  }
  return bounds;
}

LipschitzBoundResult lipschitz_bound(const Grasp& expected,
                                     const std::vector<ContactDeviation>& deviations,
                                     const LipschitzBoundOptions& options) {
  const double s = options.quality.torque_scale;
  LipschitzBoundResult result;
  result.contact_bounds = contact_bounds(expected, deviations, s, options.form);
  result.bound = *std::max_element(result.contact_bounds.begin(), result.contact_bounds.end());
  result.expected_quality = ferrari_canny(expected, options.quality);
  result.lower_quality = result.expected_quality.quality - result.bound;  // Q_l = Q(ḡ) − b

  const double tau = expected.friction;
  result.quality_scale = std::sqrt(1.0 + tau * tau);
  const double radius = grasp_radius(expected);
  double worst = 0.0;
  for (const auto& c : expected.contacts)
    worst = std::max(worst, contact_bound(tau, expected.torsion, 2.0, 2.0 * radius,
                                          (c - expected.center_of_mass).norm(), s, options.form));
  result.bound_scale = worst;  // > 0: the normal term alone is >= 2 (1 + tau)
  result.normalised_quality = result.expected_quality.quality / result.quality_scale;
  result.normalised_bound = result.bound / result.bound_scale;
  result.normalised_lower_quality = result.normalised_quality - result.normalised_bound;
  return result;
}

}  // namespace gpis::grasp
