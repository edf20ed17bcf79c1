#pragma once
#include <utility>
#include <vector>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/line_of_action.h"

namespace gpis::grasp {

// Where the contact can be, a line is discretised finely (issue 16, part 4). A scan of the
// marginals at a step of at most a quarter of the kernel's shortest length scale (a compact
// kernel's: a third of its support) bounds the first-contact probability at each scan point k by
// u_k = min(P(f_k <= 0), min_{j<k} P(f_j > 0)). Scan points with u_k > fine_mass, with the
// intervals to their neighbours, make the fine windows; each is discretised evenly with the step
// h = max(min_step, window length / points_per_window), on the points k h of the line (so a
// refined line is a subset of the even one with step h). The windows' points are scanned again
// and the windows shrunk (up to 6 passes) until the step reaches min_step or they stop shrinking
// by 10%. A window spans about +-4 sigma of the surface's position along the line
// (Phi^-1(1e-4) ~ -3.7), so that step is a fraction of the posterior's own spread when it
// exceeds min_step. The scan points with mass_tolerance < u_k (the kept windows) stay on the line
// at the coarse step (the fine step times a power of two, at most the scan's): a region whose
// points can each hold at most fine_mass of first contact (empty space with a 1e-6 chance of a
// surface, the inside of the object behind a sharp surface) moves E[c] by at most its mass times
// the coarse step. The line used is the union (exact distributions on those points, P(miss)
// included); the scan points left out carry at most `excluded_bound` = sum of their u_k of first
// contact. With no window the scan itself is used.
struct LineRefinementOptions {
  enum class Mode { Auto, Off, On };
  // Auto: on in 3-D when T is not fixed by the spec or EvaluationOptions::points_per_line (2-D
  // keeps the paper's even discretisation, with which Tables I and II are reproduced).
  Mode mode = Mode::Auto;
  double min_step = 0.0;         // <= 0: 1e-3 of the workspace's largest extent (1 mm on a 1 m box)
  int points_per_window = 32;    // a window gets at most this many steps
  double mass_tolerance = 1e-12; // scan points with u_k <= this are left out
  double fine_mass = 1e-4;       // scan points with u_k > this are refined (>= mass_tolerance)
  Eigen::Index max_points = 600; // of the refined line; windows get fewer steps beyond it
};

struct LineRefinement {
  bool refined = false;           // false: the even discretisation (Off, or 2-D under Auto)
  Eigen::Index scan_points = 0;   // of the marginal scan
  double scan_step = 0.0;
  double fine_step = 0.0;         // the smallest step used in a window
  std::vector<std::pair<double, double>> windows;  // arc-length intervals [t0, t1] discretised finely
  std::vector<std::pair<double, double>> kept_windows;  // intervals kept at coarse_step (contain windows)
  double coarse_step = 0.0;
  double excluded_bound = 0.0;    // sum of u_k over the scan points left out
};

// The refined discretisation of `line` (see above); `points` is the scan's least T (the even
// discretisation's). Throws the errors of discretise_by_count. With `memo`, the refinement
// passes keep their whitened columns there (gp::ColumnMemo): the line's joint at the same points
// then solves none of them again.
DiscretisedLine refined_line(const gp::GaussianProcess& gp, const Workspace& workspace, const LineOfAction& line,
                             Eigen::Index points, const LineRefinementOptions& options, LineRefinement* info = nullptr,
                             gp::ColumnMemo* memo = nullptr);

}  // namespace gpis::grasp
