#pragma once
// Dense value observations merged per voxel: the observations of one cubic cell (side `side`,
// cells aligned at the origin) become one, by inverse-variance weights w_i = 1 / sigma_i^2:
//   x = sum w_i x_i / W,  y = sum w_i y_i / W,  sigma^2 = 1 / W,  W = sum w_i.
// This is the best linear unbiased combination of the cell's values for an f that is linear
// inside the cell (first order in side / length scale), and it is exact for points that
// coincide: k copies of one point with noises sigma_i^2 give the same GP posterior as their
// merged observation (eq. 1 with one row). Surface samples (y = 0 exactly) and the other values
// are merged separately, so surface rows stay exact zeros. Gradient observations are kept as
// they are. The order is the first observation's order of each cell (deterministic).
// (inputs::voxel_downsample thins a point cloud before its signed-distance samples are made; this
// merges the samples themselves, with their noise.)
#include "gpis/gp/training_data.h"

namespace gpis::gp {

struct ObservationBins {
  TrainingData data;           // the merged observations
  Eigen::Index before = 0;     // value observations given
  Eigen::Index largest = 0;    // most observations merged into one
};

// Throws gpis::Error (Usage) for side <= 0 or not finite.
ObservationBins bin_observations(const TrainingData& data, double side);

}  // namespace gpis::gp
