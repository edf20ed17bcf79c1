#pragma once
// Antipodal parallel-jaw candidates in 3-D on the GPIS posterior mean (Dex-Net's antipodal
// sampler, Mahler et al. 2016/2017, run on the mean surface mu = 0 instead of a mesh).
//
// Given surface samples p on (or near) mu = 0 (e.g. area-weighted samples of the marching-
// tetrahedra mesh of the mean, libinputs), in a seeded order:
//  1. p1 is moved onto mu = 0 by one Newton step along grad mu; n1 = grad mu / |grad mu|
//     (outward; the inward normal is -n1).
//  2. An axis v is drawn uniformly in the inward friction cone at p1: v = -n1 + tau r t with t a
//     uniform tangent direction and r = sqrt(U) (uniform over the disc), normalised.
//  3. The opposite line p1 + s v, s in (0, max_width], is cast: mu at `cast_points` evenly
//     spaced points; p2 is the first crossing from mu < 0 to mu >= 0 (linear interpolation),
//     n2 = grad mu(p2) / |grad mu(p2)|.
//  4. The pair is kept if the axis lies in both friction cones, <v, -n1> >= cos(atan tau) and
//     <-v, -n2> >= cos(atan tau) (i.e. the line p1 p2 is antipodal for Coulomb friction tau),
//     and |p2 - p1| <= max_width.
//  5. Each kept pair gives `approach_samples` candidates: a jaw through (p1 + p2)/2 along v,
//     opened to max_width, with approach angles uniform in [0, 2 pi) about the axis (the lines of
//     action, and so every quality here, do not depend on the approach angle).
// Pairs closer than `min_separation` (both centres and axes) to a kept one are skipped.
// Deterministic for a seed (no threads). Fewer than `count` candidates (possibly none) are
// returned when `max_attempts` surface draws do not give enough: "no candidates" is a result.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/grasp_file.h"

namespace gpis::grasp {

struct AntipodalOptions {
  int count = 100;              // candidates wanted (>= 1)
  double max_width = 0.0;       // the jaw's maximum opening (> 0)
  double friction = 0.5;        // tau > 0 (the cone test and the candidates' friction)
  double torsion = 0.0;         // the candidates' soft-finger gamma (grasp.h)
  int approach_samples = 1;     // approach angles per kept pair (>= 1)
  int cast_points = 64;         // mu evaluations along each opposite line (>= 4)
  long max_attempts = 0;        // surface draws; 0: 20 x count
  double min_separation = 0.0;  // skip near-duplicate pairs (0: keep all)
  std::uint64_t seed = 1;
};

struct AntipodalPair {
  Eigen::Vector3d p1, p2, n1, n2;  // surface points and OUTWARD mean normals
  Eigen::Vector3d axis;            // unit, from p1 towards p2
  double width = 0.0;              // |p2 - p1|
};

struct AntipodalResult {
  std::vector<GraspSpec> candidates;  // jaw grasps (GraspSpec::jaw set), in draw order
  std::vector<AntipodalPair> pairs;   // one per candidate
  long attempts = 0, no_crossing = 0, too_wide = 0, outside_cone = 0;
};

// The mean mu and its gradient at the columns of Q (3 x q): grad from the cross covariance
// and the weights (as center_of_mass.cpp), no variances.
void mean_and_gradient(const gp::GaussianProcess& gp, const Eigen::MatrixXd& Q, Eigen::VectorXd& mean,
                       Eigen::MatrixXd& gradient);

// Throws Usage for bad options, a 2-D GPIS or no surface samples.
AntipodalResult antipodal_jaw_candidates(const gp::GaussianProcess& gp, const Workspace& workspace,
                                         const Eigen::MatrixXd& surface_points, const AntipodalOptions& options);

}  // namespace gpis::grasp
