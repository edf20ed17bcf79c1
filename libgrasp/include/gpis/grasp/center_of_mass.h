#pragma once
// Expected centre of mass of the object under shape uncertainty (paper eq. 14):
//   D(x) = P(f(x) < 0) = Phi(-mu(x) / sigma(x)),   z_bar = sum_x x D(x) / sum_x D(x)
// over the cell centres of a voxel grid of the workspace (a uniform density of
// mass, as in the paper). The grid resolution (cells per axis) is a parameter.
//
// Degenerate cases.
//  * sigma(x) = 0: D(x) = 1 if mu(x) < 0 else 0 (the limit of Phi(-mu/sigma); mu = 0 gives 0).
//  * D = 0 everywhere (nothing is inside with positive probability): degenerate is
//    set and mean is NaN; no exception (callers decide). expected_size is 0.
#include <Eigen/Core>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/line_of_action.h"

namespace gpis::grasp {

// Where the grid's points lie: the centres of resolution cells per axis (lower + (i + 1/2) h,
// h = extent / resolution), or on resolution nodes per axis that include both faces of the box
// (lower + i h, h = extent / (resolution - 1)); each node stands for a cell of measure prod h.
enum class GridPoints { CellCentres, Nodes };

struct CenterOfMassOptions {
  int resolution = 100;        // cells per axis (2-D: resolution^2, 3-D: resolution^3 cells)
  // Per-axis counts instead of `resolution` (size 2 or 3, the workspace's dimension); empty: the
  // same `resolution` on every axis.
  Eigen::VectorXi resolution_per_axis;
  GridPoints points = GridPoints::CellCentres;
  // Cells per prediction batch; 0 (the default): com_chunk(observations), the largest
  // batch whose cross-covariance fits in 32 MB, so that a 100 x 100 grid on a few
  // hundred observations is one kernel Gram and one triangular solve with 10^4
  // right-hand sides (BLAS-3). Small batches cost more than they save: each one
  // starts and stops the kernel's OpenMP team and the BLAS threads, which then
  // spin against each other on a small machine (docs/benchmarks.md, issue 5).
  Eigen::Index chunk = 0;
};

// The automatic batch: max(256, 2^22 / observations) cells.
Eigen::Index com_chunk(Eigen::Index observations);

// (Not named CenterOfMass: grasp_evaluation.h has a different struct of that name, and two
// classes of one name are one class to the linker; their inline destructors got mixed up.)
struct FieldCenterOfMass {
  Eigen::VectorXd mean;              // z_bar (NaN when degenerate)
  double expected_size = 0.0;        // sum_x D(x) * cell measure: expected area / volume inside
  bool degenerate = false;           // D == 0 on every cell
  int resolution = 0;                // the first axis' count (all of them: resolution_per_axis)
  Eigen::VectorXi resolution_per_axis;
  Eigen::MatrixXd cells;             // dim x cells: the cell centres (x fastest, then y, then z)
  Eigen::VectorXd inside_probability;  // D per cell
  int zero_variance_cells = 0;       // cells with sigma = 0 (indicator used)
};

// Cell centres lower + (i + 1/2) h, h = (upper - lower) / resolution per axis.
// Throws Usage for resolution < 1, or a grid of more than 10^8 cells.
Eigen::MatrixXd workspace_cells(const Workspace& workspace, int resolution);

// The grid of `points` with counts[i] points on axis i (x fastest, then y, then z), and the
// measure of the cell each point stands for. Throws Usage for a count < 1 (< 2 for Nodes), a
// count vector of the wrong size, or more than 10^8 points.
struct WorkspaceGrid {
  Eigen::MatrixXd points;  // dim x prod(counts)
  double cell_measure = 0.0;
};
WorkspaceGrid workspace_grid(const Workspace& workspace, const Eigen::VectorXi& counts,
                             GridPoints points = GridPoints::CellCentres);

// Eq. 14 from the posterior mean and variance at given cell centres (any
// field: the GP's, or a synthetic one). cell_measure is the area/volume of a
// cell. Throws Usage on size mismatch, negative or non-finite inputs.
FieldCenterOfMass center_of_mass_from_field(const Eigen::MatrixXd& cells, const Eigen::VectorXd& mean,
                                       const Eigen::VectorXd& variance, double cell_measure);

// Eq. 14 for a fitted GP over the workspace grid (predict with variance, in chunks).
FieldCenterOfMass expected_center_of_mass(const gp::GaussianProcess& gp, const Workspace& workspace,
                                     const CenterOfMassOptions& options = {});

}  // namespace gpis::grasp
