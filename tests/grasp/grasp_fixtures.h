#pragma once
// Grasps shared by the grasp-quality tests: hand cases and seeded random grasps.
#include <initializer_list>
#include <random>

#include <Eigen/Core>

#include "gpis/grasp/grasp.h"

namespace grasp_fixtures {

inline constexpr double kPi = 3.14159265358979323846;

inline Eigen::VectorXd vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v(i++) = x;
  return v;
}

// Two antipodal contacts on the faces x = ±a of a box, centre of mass at the origin.
inline gpis::grasp::Grasp antipodal_box(double half_width, double friction) {
  gpis::grasp::Grasp g;
  g.dim = 2;
  g.contacts = {vec({-half_width, 0.0}), vec({half_width, 0.0})};
  g.normals = {vec({1.0, 0.0}), vec({-1.0, 0.0})};  // inward: into the box
  g.center_of_mass = vec({0.0, 0.0});
  g.friction = friction;
  return g;
}

inline Eigen::VectorXd random_unit(std::mt19937_64& rng, int dim) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd v(dim);
  do {
    for (int c = 0; c < dim; ++c) v(c) = normal(rng);
  } while (v.norm() < 1e-3);
  return v.normalized();
}

// Contacts on the unit sphere/circle around z with inward normals perturbed by up to
// `spread` (radians-ish), friction in [0.2, 1]: a mix of force-closure and other grasps.
inline gpis::grasp::Grasp random_grasp(std::mt19937_64& rng, int dim, int contacts, double spread) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  gpis::grasp::Grasp g;
  g.dim = dim;
  g.center_of_mass = Eigen::VectorXd::Zero(dim);
  for (int i = 0; i < dim; ++i) g.center_of_mass(i) = 0.2 * (unit(rng) - 0.5);
  for (int i = 0; i < contacts; ++i) {
    const Eigen::VectorXd c = random_unit(rng, dim);
    g.contacts.push_back(c);
    g.normals.push_back((-c + spread * random_unit(rng, dim)).normalized());
  }
  g.friction = 0.2 + 0.8 * unit(rng);
  return g;
}

}  // namespace grasp_fixtures
