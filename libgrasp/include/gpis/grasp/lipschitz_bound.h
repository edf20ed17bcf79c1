#pragma once
// The Lipschitz bound on the grasp quality under shape uncertainty (Sec. VI.A–B, VI.D;
// Theorem 3 of Pokorny & Kragic [6]).
//
// With w = a + s b × r (|(a, b)| <= 1, r = c − z, s the torque scale) one has |w| <= 1 + s|r|
// and |w − w'| <= s|r − r'|, so eq. 20 changes by at most
//   |h_i(g) − h_i(g')| <= (1 + tau) (|n_i − n_i'| (1 + s|r_i|) + s |r_i − r_i'|)
// (the line after Theorem 3 in the paper, s = 1); a soft finger's torsion term s gamma |<b, n_i>|
// adds s gamma |n_i − n_i'| (grasp.h). The max over contacts and the min over u
// keep the bound, so |q(g) − q(g')| <= max_i of it <= L d(g, g') (Theorem 3).
//
// Note on eq. 22 of the draft: its b_i = (1 + tau)|Δn_i|(1 + |r̄_i|) + |Δc_i| drops the
// factor (1 + tau) on the contact term that the derivation above carries. The default here
// is the derived form; ContactBoundForm::PaperEq22 reproduces the draft's numbers.
#include <vector>

#include "gpis/grasp/ferrari_canny.h"
#include "gpis/grasp/grasp.h"

namespace gpis::grasp {

// Expected deviations of one contact from its expected grasp (plain numbers, >= 0):
// contact = E|(c_i − z) − (c̄_i − z̄)| (= E|c_i − c̄_i| when z is fixed), normal = E|n_i − n̄_i|.
struct ContactDeviation {
  double contact = 0.0;
  double normal = 0.0;
};

// L = (1 + tau)(1 + r) of Theorem 3 for grasps with every |c_i − z| <= radius. With a torque
// scale s it is (1 + tau) max(1 + s r, s) (from the bound above); s = 1 gives the paper's L.
// Throws Usage for tau <= 0, radius < 0, s <= 0 or non-finite values.
double lipschitz_constant(double friction, double radius, double torque_scale = 1.0);

// r(g) = max_i |c_i − z|.
double grasp_radius(const Grasp& g);

// d(g, g') = sum_i |(c_i − z) − (c'_i − z')| + sum_i |n_i − n'_i| (Theorem 3). Throws Usage if
// the grasps differ in dimension or number of contacts (each must validate).
double grasp_distance(const Grasp& g, const Grasp& other);

enum class ContactBoundForm {
  Derived,    // b_i = (1 + tau)(|Δn_i|(1 + s|r̄_i|) + s|Δc_i|)        (default; see above)
  PaperEq22,  // b_i = (1 + tau)|Δn_i|(1 + s|r̄_i|) + s|Δc_i|           (the draft's eq. 22)
              // (both + s gamma |Δn_i| for soft fingers)
};

struct LipschitzBoundOptions {
  FerrariCannyOptions quality;  // how Q(ḡ) is computed (torque_scale is used for b too)
  ContactBoundForm form = ContactBoundForm::Derived;
};

struct LipschitzBoundResult {
  QualityResult expected_quality;   // Q(ḡ): the signed Ferrari–Canny quality of ḡ
  std::vector<double> contact_bounds;  // b_i, r̄_i = c̄_i − z̄
  double bound = 0.0;                  // b = max_i b_i (eq. 22)
  double lower_quality = 0.0;          // Q_l = Q(ḡ) − b (Sec. VI.D)
  // Sec. VI.D "project both Q(ḡ) and b to the unit ball, then subtract", made exact: each is
  // divided by its own upper bound, so both lie in [−1, 1] / [0, 1]:
  //  quality_scale = sqrt(1 + tau²): every primitive force has |f| = sqrt(1 + tau²), and a
  //    ball of radius Q inside the wrench hull projects into the force hull, so Q <= that;
  //  bound_scale = b_i with the worst deviations |Δn_i| = 2 (a flipped normal) and
  //    |Δc_i| = 2 r̄ (a contact moved across the ball of radius r̄ = max_i |r̄_i| around z̄),
  //    maximised over i, in the chosen form. normalised_bound can exceed 1 only if the
  //    given contact deviations exceed 2 r̄.
  double quality_scale = 1.0;
  double bound_scale = 1.0;
  double normalised_quality = 0.0;        // Q(ḡ) / quality_scale
  double normalised_bound = 0.0;          // b / bound_scale
  double normalised_lower_quality = 0.0;  // normalised_quality − normalised_bound
};

// b_i for each contact of the expected grasp. Throws Usage for a wrong number of deviations
// and Input for negative or non-finite deviations (the grasp is validated).
std::vector<double> contact_bounds(const Grasp& expected,
                                   const std::vector<ContactDeviation>& deviations,
                                   double torque_scale = 1.0,
                                   ContactBoundForm form = ContactBoundForm::Derived);

// Q(ḡ), b, Q_l and the normalised variant for the expected grasp ḡ.
LipschitzBoundResult lipschitz_bound(const Grasp& expected,
                                     const std::vector<ContactDeviation>& deviations,
                                     const LipschitzBoundOptions& options = {});

}  // namespace gpis::grasp
