#pragma once
// Readers for the CSV files the `gpis` tool takes (schema: docs/cli.md).
//
// Training data: a header naming the columns, then one observation per line.
//   coordinates  x,y        (2-D)  or x,y,z (3-D)                    required
//   value        exactly one of f | sdf | tsdf | value               required
//   noise        per-point noise of the value (eq. 1, one sigma_i per point)  optional
//   normals      nx,ny[,nz]: an observed gradient of f at the point  optional
// Column order is free; names are case-insensitive; blank lines and lines
// starting with '#' are skipped. The seed files (x,y,tsdf,noise,nx,ny) load as is.
//
// Every problem is a gpis::Error (Input) with the message
//   "file:line: what is wrong (what was expected)".
#include <Eigen/Core>
#include <optional>
#include <string>

#include "gpis/gp/kernel.h"
#include "gpis/gp/training_data.h"

namespace gpis::gp {

struct CsvOptions {
  // What the noise column holds. The paper's authors add the seed files' noise
  // column directly to the diagonal of K (a variance); see docs/cli.md.
  enum class NoiseMeaning { Variance, StandardDeviation };
  NoiseMeaning noise_meaning = NoiseMeaning::Variance;
  // When set, the noise column (if any) is ignored and every value gets this
  // standard deviation. Without it a file with no noise column is rejected.
  std::optional<double> fixed_noise_std;

  // Normals: ignored, or used as gradient observations of f (with variance
  // gradient_noise_std^2 per component). A zero normal means "no normal here"
  // and is skipped (the seed files have nx = ny = 0 far from the surface).
  enum class Normals { Ignore, Gradients };
  Normals normals = Normals::Ignore;
  double gradient_noise_std = 0.1;
};

// Reads training observations. The result passes TrainingData::validate().
TrainingData read_training_csv(const std::string& path, const CsvOptions& options = {});

// Reads query points (columns x,y for dim 2, x,y,z for dim 3; any other
// columns are ignored, so a training file can be used as a query file).
// Returns a dim x q matrix.
Points read_points_csv(const std::string& path, int dim);

}  // namespace gpis::gp
