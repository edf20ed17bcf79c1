#pragma once
// Lines of action gamma(t) through a bounded box workspace R (paper Sec. V,
// Fig. 3): a gripper contact starts at a and moves along a direction until the
// line leaves R at b. The line is discretised evenly (Sec. V.A, "we discretize
// along the line gamma(t) evenly") by a point count T or by a step length.
#include <Eigen/Core>

namespace gpis::grasp {

// Axis-aligned box R = [lower, upper] in 2-D or 3-D.
struct Workspace {
  Eigen::VectorXd lower, upper;
  int dim() const { return static_cast<int>(lower.size()); }
  // Throws gpis::Error (Usage) unless dim is 2 or 3, sizes agree, values are
  // finite and lower < upper in every coordinate.
  void validate() const;
  bool contains(const Eigen::VectorXd& x) const;  // closed box
};

// gamma(t) = start + t * direction / |direction|, t >= 0 (t is arc length).
struct LineOfAction {
  Eigen::VectorXd start;      // a, must lie in R
  Eigen::VectorXd direction;  // need not be unit; must be non-zero
};

// The evenly discretised segment [a, b] of a line of action.
struct DiscretisedLine {
  Eigen::VectorXd a, b;     // start and exit point of R
  Eigen::VectorXd unit;     // unit direction
  double length = 0.0;      // |b - a|
  double step = 0.0;        // arc length between consecutive points
  Eigen::VectorXd t;        // T arc-length parameters, t(0) = 0
  Eigen::MatrixXd points;   // dim x T, column k = gamma(t_k)
  Eigen::Index size() const { return t.size(); }
};

constexpr Eigen::Index kMaxLinePoints = 100000;  // larger T is rejected as absurd

// The line's first `count` points (1 <= count <= T; Usage otherwise), ending at the last of them.
DiscretisedLine line_prefix(const DiscretisedLine& line, Eigen::Index count);

// Arc length from line.start to where the ray leaves R. Throws gpis::Error
// (Usage) naming the parameter for a zero/non-finite direction, a start outside
// R, mismatched dimensions, or a ray that leaves R at once (zero length: the
// start lies on the boundary and the direction points outwards).
double exit_distance(const Workspace& workspace, const LineOfAction& line);

// T evenly spaced points from a to b inclusive. Throws Usage for T < 2 or
// T > kMaxLinePoints, plus the errors of exit_distance.
DiscretisedLine discretise_by_count(const Workspace& workspace, const LineOfAction& line,
                                    Eigen::Index T);

// Points a + k * step for k = 0, 1, ... while inside [a, b] (b itself is
// included when the length is a multiple of step up to round-off). Throws Usage
// for step <= 0 or non-finite, or when that gives T < 2 or T > kMaxLinePoints.
DiscretisedLine discretise_by_step(const Workspace& workspace, const LineOfAction& line,
                                   double step);

// T evenly spaced points on the segment from a to b inclusive (a line of action given by its two
// end points, with no workspace). Throws Usage for T < 2 or T > kMaxLinePoints, end points of
// different or unsupported sizes (2 or 3), non-finite values, or a = b.
DiscretisedLine discretise_segment(const Eigen::VectorXd& a, const Eigen::VectorXd& b, Eigen::Index T);

}  // namespace gpis::grasp
