#pragma once
// Ferrari–Canny L1 grasp quality Q_l^-(g) and the exact circular-cone quality q(g)
// (Sec. VI.A, eqs. 15–21; Ferrari & Canny [5], Pokorny & Kragic [6]).
//
// Conventions (both qualities):
// - Contact force bound: the friction cone is C(n) = {n + t : t ⊥ n, |t| <= tau}, i.e. the
//   normal component of each contact force is 1 (this is the set whose support function is
//   eq. 19). Its l edges are f_j = n + tau (cos θ_j t1 + sin θ_j t2), θ_j = 2πj/l, inscribed
//   in the circle; in 2-D the cone is exactly the segment between the 2 edges n ± tau J n.
// - Soft fingers (Grasp::torsion gamma > 0, 3-D): each contact also transmits a torque t n with
//   |t| <= gamma f_n, so each edge gives two wrenches (f_j, s ((c − z) × f_j ± gamma n)).
//   FerrariCannyOptions::edges = UnitEdge gives unit edges f_j / |f_j| instead (as some
//   planners normalise them); 3-D edges use the contact's tangent_frame(n) (grasp.h).
// - Primitive wrench of a force f at contact c: (f, s (c − z) × f), with s = torque_scale
//   (default 1 = no scaling, which is what the Lipschitz constant of Theorem 3 assumes). In
//   2-D the torque is the scalar r_x f_y − r_y f_x and the wrench space is 3-D; in 3-D it is 6-D.
// - The returned quality is SIGNED: q = min_{|u|=1} h_W(u) for W the convex hull of the
//   primitive wrenches (eq. 21). If the origin is strictly inside W (force closure), q > 0 is
//   the distance from the origin to the boundary of W (min over facets of the facet offset).
//   If the origin is outside W, q = −d(0, W) < 0. The paper's Q = max(0, q) (eq. 15).
// - Degenerate wrench sets (W not full-dimensional, e.g. all normals parallel in 2-D): there is
//   no force closure; q = −d(0, W) (0 if the origin lies in the flat W), force_closure = false
//   and status = "degenerate". This is exactly the support-function value min_u h_W(u).
// Nothing is ever printed: Qhull's messages go to /dev/null. The result is never NaN.
#include <string>

#include <Eigen/Core>

#include "gpis/grasp/grasp.h"

namespace gpis::grasp {

struct QualityResult {
  double quality = 0.0;        // signed q (see above); finite
  bool force_closure = false;  // quality > 0 (above a relative tolerance) on a full hull
  // "force_closure", "not_force_closure" (origin outside the hull or on its boundary),
  // "degenerate" (the wrenches span less than the wrench space), "qhull_failed" (Qhull
  // reported an error on a full-rank set; quality is then −d(0, W) or 0, not force closure).
  std::string status;
};

enum class HullMethod {
  Automatic,  // enumeration for 3-D wrench spaces with <= 16 wrenches (2-D grasps), else Expanding
  Qhull,      // Qhull's reentrant library (libqhull_r) in any wrench dimension
  Enumerate,  // exact facet enumeration over point triples; 3-D wrench space (2-D grasps) only
  Expanding,  // expanding-polytope search (expanding_polytope.h) in wrench dimensions 3..6, with
              // Qhull when it cannot certify its polytope or in other dimensions
};

// The length of each friction-cone edge force f_j.
enum class EdgeNormalisation {
  UnitNormalComponent,  // f_j = n + tau (...): normal component 1 (eq. 19's set; the default)
  UnitEdge,             // f_j / |f_j|, |f_j| = sqrt(1 + tau^2): every wrench, torsion included,
                        // is divided by sqrt(1 + tau^2), and so is the quality
};

struct FerrariCannyOptions {
  int cone_edges = 8;         // l, the edges per friction cone in 3-D (>= 3); 2-D always uses 2
  double torque_scale = 1.0;  // s > 0, multiplies every torque component
  HullMethod hull_method = HullMethod::Automatic;
  EdgeNormalisation edges = EdgeNormalisation::UnitNormalComponent;
};

// The primitive wrenches as columns: (dim == 2 ? 3 : 6) x (m * edges), or 6 x (2 m edges) for soft
// fingers (g.torsion = gamma > 0: each edge with torsion +-gamma n, grasp.h). Validates g and options.
Eigen::MatrixXd primitive_wrenches(const Grasp& g, const FerrariCannyOptions& options = {});

// Q_l^-(g) of the grasp (validates it; throws gpis::Error on bad input, see Grasp::validate).
QualityResult ferrari_canny(const Grasp& g, const FerrariCannyOptions& options = {});

// The signed quality of an arbitrary set of wrenches (columns), as above. Throws Usage for
// an empty or non-finite set, a wrench whose norm overflows a double, or
// HullMethod::Enumerate on a wrench space other than 3-D.
QualityResult wrench_set_quality(const Eigen::MatrixXd& wrenches,
                                 HullMethod method = HullMethod::Automatic);

// Euclidean distance from the origin to conv(columns of points), Wolfe's minimum-norm-point
// algorithm (Wolfe 1976), exact up to rounding for any dimension and any (also flat) set.
double distance_to_hull(const Eigen::MatrixXd& points);

// --- Exact circular-cone quality (eqs. 19–21) ---------------------------------------------

// h_{S(g)}(u) = max_i h_{W_i}(u) with eq. 20: h_{W_i}(a, b) = <n_i, w> + tau |n_i × w|,
// w = a + s b × (c_i − z). In 2-D u = (a_x, a_y, b), w = a + s b J(c_i − z) with J the +90°
// rotation, and n × w is the scalar cross product. u need not be a unit vector.
double support_function(const Grasp& g, const Eigen::VectorXd& u, double torque_scale = 1.0);

struct ExactQualityOptions {
  double torque_scale = 1.0;
  int direction_samples = 0;  // random unit directions to start from; 0 = 4000 (2-D), 40000 (3-D)
  int refinements = 12;       // best samples refined by restarted Nelder–Mead on the sphere
  unsigned long long seed = 1;
};

// q(g) = min_{|u|=1} h_{S(g)}(u) (eq. 21) by dense random sampling of directions followed by
// Nelder–Mead refinement in tangent coordinates of the sphere (restarted until it stalls).
// Any direction gives an upper bound, so the result is >= the true q up to the refinement
// accuracy. status/force_closure as for ferrari_canny (degenerate sets are detected with the
// primitive-wrench rank of the 2-edge / 8-edge cone).
QualityResult exact_quality(const Grasp& g, const ExactQualityOptions& options = {});

}  // namespace gpis::grasp
