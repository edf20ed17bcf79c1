#pragma once
// Rendering a bundled object to a noisy truncated signed-distance grid (TSDF),
// the input of the paper's Fig. 2: each grid node gets the object's signed
// distance, truncated to [-tau, tau], plus Gaussian noise of standard deviation
// sigma; the training set holds one value observation per kept node with
// noise variance sigma^2 (eq. 1 with one sigma_i per point).
//
// Units: `truncation` and `noise_std` are in grid cells (multiples of the node
// spacing h), in 2-D and 3-D alike. The 2-D workspace [1, 25]^2 at resolution 25
// has h = 1, so the defaults give the seed objects' grids: TSDF in [-1, 1] grid
// units. Values and noise in the training set are in world units (tau * h, sigma * h).
//
// Occlusion (`occlude`, like the seed *_observed.csv files): a node is kept only
// if a camera at `view_position` sees it, i.e. the ray from the camera to the
// node meets no surface before (node distance - tau). This is KinectFusion's
// projective rule: nodes in front of the visible surface and up to tau behind it
// are observed; the object's far side and its shadow are not.
//
// Deterministic for a seed: the noise at a node depends on the seed and the
// node only (one draw per node in grid order, whatever is later dropped).
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "gpis/gp/training_data.h"
#include "gpis/inputs/grid_io.h"

namespace gpis::inputs {

struct TsdfOptions {
  int resolution = 25;            // nodes per axis (3-D: resolution^3 voxels), spanning the workspace
  double truncation = 1.0;        // tau, in grid cells
  double noise_std = 0.05;        // per-node sigma, in grid cells (> 0)
  std::uint64_t seed = 1;
  bool keep_truncated = true;     // false drops nodes with |f| >= tau
  int thin_truncated_stride = 1;  // keep a truncated node only when each index is a multiple of this
  bool occlude = false;           // drop nodes hidden from view_position
  Eigen::VectorXd view_position;  // camera centre for `occlude`; empty: default_view_position(object)
};

struct TsdfRendering {
  gp::TrainingData data;       // kept nodes: X, noisy y, noise_var
  Eigen::MatrixXd normals;     // dim x n: exact SDF gradient at kept nodes, zero at truncated ones
  Grid truth;                  // noise-free TSDF (truncated to [-tau, tau]) at every node
  Grid noisy;                  // truth + noise at every node
  std::vector<bool> observed;  // per node: seen from the view (all true without `occlude`)
  GridSelection selection;     // counts: nodes, truncated, kept, kept truncated
  double spacing = 1.0;        // h, world units per grid cell
};

TsdfRendering render_tsdf_full(const std::string& object, const TsdfOptions& options = {});
gp::TrainingData render_tsdf(const std::string& object, const TsdfOptions& options = {});

// The noise-free TSDF grid (untruncated SDF when truncation is infinity).
Grid ground_truth_tsdf(const std::string& object, const TsdfOptions& options = {});

// The default view of a TSDF rendering with `occlude`: a camera well outside
// the workspace, 2-D at (13, -23), below the object (the seed objects' views
// are from low y); 3-D at (0.5, -0.8, 1.1) m, in front (-y) and above (+z).
Eigen::VectorXd default_view_position(const std::string& object);

}  // namespace gpis::inputs
