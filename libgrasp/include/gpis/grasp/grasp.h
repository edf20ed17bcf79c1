#pragma once
// A grasp g = {c_1..c_m, n_1..n_m, z, tau} (Sec. VI.A of the paper, after Pokorny & Kragic [6]),
// with an optional soft-finger torsional friction gamma (3-D).
//
// Contact models (3-D):
// - point contact with friction (gamma = 0): a contact transmits forces f in the friction cone;
// - soft finger (gamma > 0): it also transmits a torque t n about its normal with |t| <= gamma f_n
//   (Murray, Li & Sastry, "A Mathematical Introduction to Robotic Manipulation", 1994, Sec. 5.2,
//   the soft-finger contact). gamma has units of length. A circular contact patch of radius a with
//   uniform pressure and Coulomb coefficient tau resists at most
//   integral_0^a tau (f_n / (pi a^2)) r 2 pi r dr = (2/3) tau a f_n about the normal
//   (Goyal, Ruina & Papadopoulos 1991, the uniform-pressure disc), so gamma = (2/3) tau a
//   (soft_finger_torsion below).
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gpis/error.h"

namespace gpis::grasp {

struct Grasp {
  int dim = 2;                             // 2 or 3
  std::vector<Eigen::VectorXd> contacts;   // c_i, each of size dim
  // n_i: INWARD unit contact normals, pointing INTO the object, i.e. the direction
  // a frictionless finger pushes: n_i = -grad f(c_i) / |grad f(c_i)| for an implicit
  // surface f that is negative inside. The friction cone C(n_i) is built around n_i.
  std::vector<Eigen::VectorXd> normals;
  Eigen::VectorXd center_of_mass;          // z, the torque origin, size dim
  double friction = 0.5;                   // tau (the paper's friction coefficient), > 0
  double torsion = 0.0;                    // gamma >= 0, soft-finger torsional friction (3-D only)

  int num_contacts() const { return static_cast<int>(contacts.size()); }
  bool soft_finger() const { return torsion > 0.0; }

  // Throws gpis::Error: Usage for a bad dimension or friction, fewer than two
  // contacts, or contacts/normals of a different count or size than dim; Input for
  // non-finite values, zero or non-unit normals (| |n| - 1 | > 1e-6) and coincident
  // contacts (|c_i - c_j| <= 1e-12 (1 + max |c|)).
  void validate() const {
    if (dim != 2 && dim != 3)
      throw usage_error("grasp: dimension must be 2 or 3 (got " + std::to_string(dim) + ")");
    if (!std::isfinite(friction) || friction <= 0.0)
      throw usage_error("grasp: friction coefficient must be finite and > 0 (got " +
                        std::to_string(friction) + ")");
    if (!std::isfinite(torsion) || torsion < 0.0)
      throw usage_error("grasp: torsion (soft-finger gamma) must be finite and >= 0 (got " +
                        std::to_string(torsion) + ")");
    if (torsion > 0.0 && dim != 3)
      throw usage_error("grasp: torsion (soft-finger contacts) needs a 3-D grasp");
    if (contacts.size() < 2)
      throw usage_error("grasp: at least 2 contacts are needed (got " +
                        std::to_string(contacts.size()) + ")");
    if (normals.size() != contacts.size())
      throw usage_error("grasp: " + std::to_string(contacts.size()) + " contacts but " +
                        std::to_string(normals.size()) + " normals");
    if (center_of_mass.size() != dim)
      throw usage_error("grasp: centre of mass has size " +
                        std::to_string(center_of_mass.size()) + ", expected " + std::to_string(dim));
    if (!center_of_mass.allFinite()) throw input_error("grasp: centre of mass is not finite");
    double scale = 0.0;
    for (std::size_t i = 0; i < contacts.size(); ++i) {
      const std::string which = " " + std::to_string(i);
      if (contacts[i].size() != dim || normals[i].size() != dim)
        throw usage_error("grasp: contact/normal" + which + " has the wrong size (expected " +
                          std::to_string(dim) + ")");
      if (!contacts[i].allFinite()) throw input_error("grasp: contact" + which + " is not finite");
      if (!normals[i].allFinite()) throw input_error("grasp: normal" + which + " is not finite");
      const double length = normals[i].norm();
      if (std::abs(length - 1.0) > 1e-6)
        throw input_error("grasp: normal" + which + " is not a unit vector (|n| = " +
                          std::to_string(length) + ")");
      scale = std::max(scale, contacts[i].norm());
    }
    for (std::size_t i = 0; i < contacts.size(); ++i)
      for (std::size_t j = i + 1; j < contacts.size(); ++j)
        if ((contacts[i] - contacts[j]).norm() <= 1e-12 * (1.0 + scale))
          throw input_error("grasp: contacts " + std::to_string(i) + " and " + std::to_string(j) +
                            " coincide");
  }
};

// gamma = (2/3) tau a for a uniform-pressure circular patch of radius a (see above).
inline double soft_finger_torsion(double friction, double patch_radius) {
  return 2.0 / 3.0 * friction * patch_radius;
}

// The tangent frame of a 3-D contact with unit normal n: unit t1, t2 with (t1, t2, n) a
// right-handed orthonormal frame, t2 = n x t1. t1 = n x e_k / |n x e_k| for e_k the axis of n's
// smallest |component| (the first such axis on a tie): a deterministic choice, the one the
// friction cone's edges n + tau (cos th_j t1 + sin th_j t2), th_j = 2 pi j / l, are built on.
struct TangentFrame {
  Eigen::Vector3d t1, t2;
};
inline TangentFrame tangent_frame(const Eigen::Vector3d& n) {
  Eigen::Index axis = 0;
  n.cwiseAbs().minCoeff(&axis);
  TangentFrame frame;
  frame.t1 = n.cross(Eigen::Vector3d::Unit(axis)).normalized();
  frame.t2 = n.cross(frame.t1);
  return frame;
}

// "soft_finger" or "point" (the name reports carry).
inline std::string contact_model_name(double torsion) { return torsion > 0.0 ? "soft_finger" : "point"; }

}  // namespace gpis::grasp
