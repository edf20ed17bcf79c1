#pragma once
// Internal: the bundled objects' signed distance functions, evaluated one point
// at a time (2-D points use x, y with z = 0; their gradients have z = 0).
#include <Eigen/Core>
#include <functional>
#include <string>

#include "gpis/inputs/objects.h"

namespace gpis::inputs::detail {

using Vec3 = Eigen::Vector3d;
// Returns f(p); writes the outward unit gradient to *gradient when non-null.
using SdfFunction = std::function<double(const Vec3& p, Vec3* gradient)>;

struct Shape {
  ObjectInfo info;
  SdfFunction sdf;
};

// Throws gpis::Error (Usage) listing the valid names.
const Shape& shape(const std::string& name);

// Column `j` of a dim x n matrix as a 3-vector (z = 0 in 2-D).
inline Vec3 lift(const Eigen::MatrixXd& points, Eigen::Index j) {
  Vec3 p = Vec3::Zero();
  for (Eigen::Index d = 0; d < points.rows(); ++d) p(d) = points(d, j);
  return p;
}

}  // namespace gpis::inputs::detail

namespace gpis::inputs::detail {

// Sphere tracing (marching by the SDF value, safe because f is 1-Lipschitz)
// from `origin` along the unit direction `dir`: the first t in [0, t_max] with
// f(origin + t dir) < eps, or +infinity when the ray leaves [0, t_max] first
// (or creeps along a grazing surface for more than max_steps steps).
double sphere_trace(const Shape& shape, const Vec3& origin, const Vec3& dir, double t_max, double eps,
                    int max_steps = 4000);

// Size of an object's workspace (the longest side), the length scale for tolerances.
double workspace_extent(const ObjectInfo& info);

// A default camera position: the workspace centre with y moved to `back` extents below the
// workspace's lower y and, in 3-D, z raised `up` extents above the centre (up unused in 2-D).
Eigen::VectorXd default_camera_position(const ObjectInfo& info, double back, double up);

}  // namespace gpis::inputs::detail
