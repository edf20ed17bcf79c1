#include "gpis/grasp/line_of_action.h"

#include <cmath>
#include <limits>
#include <string>

#include "gpis/error.h"

namespace gpis::grasp {

void Workspace::validate() const {
  if (lower.size() != upper.size())
    throw usage_error("workspace: lower has " + std::to_string(lower.size()) +
                      " coordinates but upper has " + std::to_string(upper.size()));
  if (lower.size() != 2 && lower.size() != 3)
    throw usage_error("workspace: dimension must be 2 or 3, got " + std::to_string(lower.size()));
  for (Eigen::Index i = 0; i < lower.size(); ++i) {
    if (!std::isfinite(lower(i)) || !std::isfinite(upper(i)))
      throw usage_error("workspace: bounds must be finite");
    if (!(lower(i) < upper(i)))
      throw usage_error("workspace: lower < upper required in coordinate " + std::to_string(i));
  }
}

bool Workspace::contains(const Eigen::VectorXd& x) const {
  return x.size() == lower.size() && (x.array() >= lower.array()).all() &&
         (x.array() <= upper.array()).all();
}

double exit_distance(const Workspace& workspace, const LineOfAction& line) {
  workspace.validate();
  const int dim = workspace.dim();
  if (line.start.size() != dim)
    throw usage_error("line of action: start has " + std::to_string(line.start.size()) +
                      " coordinates, workspace has " + std::to_string(dim));
  if (line.direction.size() != dim)
    throw usage_error("line of action: direction has " + std::to_string(line.direction.size()) +
                      " coordinates, workspace has " + std::to_string(dim));
  if (!line.start.allFinite()) throw usage_error("line of action: start is not finite");
  if (!line.direction.allFinite()) throw usage_error("line of action: direction is not finite");
  const double norm = line.direction.norm();
  if (!(norm > 0.0)) throw usage_error("line of action: direction is zero");
  if (!workspace.contains(line.start))
    throw usage_error("line of action: start lies outside the workspace");
  const Eigen::VectorXd unit = line.direction / norm;
  // Slab method: the ray leaves the box at the smallest positive exit distance.
  double t_exit = std::numeric_limits<double>::infinity();
  for (int i = 0; i < dim; ++i) {
    if (unit(i) > 0.0) t_exit = std::min(t_exit, (workspace.upper(i) - line.start(i)) / unit(i));
    if (unit(i) < 0.0) t_exit = std::min(t_exit, (workspace.lower(i) - line.start(i)) / unit(i));
  }
  const double scale = (workspace.upper - workspace.lower).norm();
  if (!(t_exit > 1e-12 * scale))
    throw usage_error(
        "line of action: zero length inside the workspace (start on the boundary, direction "
        "pointing outwards)");
  return t_exit;
}

namespace {
DiscretisedLine make_line(const LineOfAction& line, double length, Eigen::Index T, double step) {
  DiscretisedLine out;
  out.unit = line.direction / line.direction.norm();
  out.a = line.start;
  out.b = line.start + length * out.unit;
  out.length = length;
  out.step = step;
  out.t = Eigen::VectorXd::LinSpaced(T, 0.0, step * static_cast<double>(T - 1));
  out.points.resize(line.start.size(), T);
  for (Eigen::Index k = 0; k < T; ++k) out.points.col(k) = out.a + out.t(k) * out.unit;
  return out;
}

void check_point_count(Eigen::Index T) {
  if (T < 2) throw usage_error("line of action: T (point count) must be >= 2, got " + std::to_string(T));
  if (T > kMaxLinePoints)
    throw usage_error("line of action: T (point count) = " + std::to_string(T) + " is absurd (maximum " +
                      std::to_string(kMaxLinePoints) + ")");
}

// T points from line.start over `length`, the last one exactly at b.
DiscretisedLine make_counted_line(const LineOfAction& line, double length, Eigen::Index T) {
  DiscretisedLine out = make_line(line, length, T, length / static_cast<double>(T - 1));
  out.t(T - 1) = length;  // exact end point
  out.points.col(T - 1) = out.b;
  return out;
}
}  // namespace

DiscretisedLine discretise_by_count(const Workspace& workspace, const LineOfAction& line,
                                    Eigen::Index T) {
  check_point_count(T);
  return make_counted_line(line, exit_distance(workspace, line), T);
}

DiscretisedLine discretise_segment(const Eigen::VectorXd& a, const Eigen::VectorXd& b, Eigen::Index T) {
  check_point_count(T);
  if ((a.size() != 2 && a.size() != 3) || b.size() != a.size())
    throw usage_error("line of action: end points of sizes " + std::to_string(a.size()) + " and " +
                      std::to_string(b.size()) + " (expected two points of dimension 2 or 3)");
  if (!a.allFinite() || !b.allFinite()) throw usage_error("line of action: an end point is not finite");
  const double length = (b - a).norm();
  if (!(length > 0.0)) throw usage_error("line of action: the end points coincide (zero length)");
  DiscretisedLine out = make_counted_line({a, b - a}, length, T);
  out.b = b;  // exactly, not a + length * unit
  out.points.col(T - 1) = b;
  return out;
}

DiscretisedLine discretise_by_step(const Workspace& workspace, const LineOfAction& line,
                                   double step) {
  if (!std::isfinite(step) || !(step > 0.0))
    throw usage_error("line of action: step must be positive and finite");
  const double length = exit_distance(workspace, line);
  const double count = std::floor(length / step * (1.0 + 1e-12)) + 1.0;
  if (count < 2.0)
    throw usage_error("line of action: step " + std::to_string(step) +
                      " is longer than the line (" + std::to_string(length) + "), T < 2");
  if (count > static_cast<double>(kMaxLinePoints))
    throw usage_error("line of action: step " + std::to_string(step) + " gives an absurd T (> " +
                      std::to_string(kMaxLinePoints) + ")");
  return make_line(line, length, static_cast<Eigen::Index>(count), step);
}

DiscretisedLine line_prefix(const DiscretisedLine& line, Eigen::Index count) {
  if (count < 1 || count > line.size())
    throw usage_error("line prefix: " + std::to_string(count) + " of " + std::to_string(line.size()) + " points");
  DiscretisedLine out = line;
  out.t = line.t.head(count);
  out.points = line.points.leftCols(count);
  out.b = out.points.col(count - 1);
  out.length = out.t(count - 1);
  return out;
}

}  // namespace gpis::grasp
