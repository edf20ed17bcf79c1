#pragma once
// Signed-distance (SDF) and truncated signed-distance (TSDF) grids: readers,
// writers, and the conversion to a GPIS training set (values of f at the cell
// centres, eq. 1 with one sigma_i per cell).
//
// A Grid holds values at the nodes origin + spacing .* (i, j[, k]), with x
// fastest: linear index = i + nx * (j + ny * k). The seed objects' frame is
// origin (1, 1), spacing 1, size 25 x 25 (x = column, y = row).
//
// ---- Plain text grid format ("gpis-grid 1") ----
//   # comments (a '#' to the end of a line) and blank lines anywhere
//   gpis-grid 1                 first line that is not a comment
//   dim 2                       2 or 3
//   size 25 25                  nx ny [nz], each >= 1
//   origin 1 1                  coordinates of node (0, 0[, 0])     (default 1 ... 1)
//   spacing 1 1                 node spacing along x, y[, z], > 0  (default 1 ... 1)
//   values                      then exactly nx*ny[*nz] finite numbers, x fastest,
//   1 1 1 0.5 ...               separated by any whitespace and line breaks
// Keys other than values may come in any order; dim and size are required.
//
// ---- numpy .npy ----
// Versions 1.0, 2.0 and 3.0 headers; dtype '<f8' or '<f4'; C or Fortran order;
// 2-D arrays of shape (ny, nx) (row = y, column = x, like the seed grids) and
// 3-D arrays of shape (nz, ny, nx). The file carries no origin or spacing: the
// reader takes them from NpyReadOptions (default origin 1, spacing 1, the seed
// frame). The writer writes version 1.0, C order, '<f8' unless told otherwise.
//
// Every reading problem is a gpis::Error (Input) whose message names the file
// and the line (text) or byte offset (npy): "file:line: ..." or
// "file: byte N: ...": a truncated file, a header that lies about the counts,
// dimensions that do not match the values, non-finite values.
#include <Eigen/Core>
#include <limits>
#include <string>

#include "gpis/gp/training_data.h"

namespace gpis::inputs {

struct Grid {
  int dim = 2;
  Eigen::VectorXi size;     // dim: nodes along x, y[, z]
  Eigen::VectorXd origin;   // dim: coordinates of node (0, 0[, 0])
  Eigen::VectorXd spacing;  // dim: > 0
  Eigen::VectorXd values;   // size.prod(), x fastest

  Eigen::Index num_cells() const;  // the product of size (values must have this many entries)
  // Integer index (i, j[, k]) of a linear index.
  Eigen::VectorXi cell_index(Eigen::Index linear) const;
  // Coordinates of a node; all nodes as a dim x num_cells matrix.
  Eigen::VectorXd point(Eigen::Index linear) const;
  Eigen::MatrixXd points() const;
  // Throws gpis::Error (Input) naming `source` when sizes disagree or a value
  // or the geometry is not finite / not positive.
  void validate(const std::string& source = "grid") const;
};

// A regular grid of `resolution` nodes per axis spanning [lower, upper] (both
// included), values zero.
Grid make_grid(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, int resolution);

Grid read_text_grid(const std::string& path);
void write_text_grid(const std::string& path, const Grid& grid);  // write-then-rename

struct NpyReadOptions {
  Eigen::VectorXd origin;   // empty: 1 on every axis
  Eigen::VectorXd spacing;  // empty: 1 on every axis
};
Grid read_npy_grid(const std::string& path, const NpyReadOptions& options = {});

struct NpyWriteOptions {
  bool float32 = false;        // '<f4' instead of '<f8'
  bool fortran_order = false;  // write the data in Fortran (column-major) order
  int version = 1;             // 1, 2 or 3 (header format)
};
void write_npy_grid(const std::string& path, const Grid& grid, const NpyWriteOptions& options = {});

// Grid -> training set.
struct GridTrainingOptions {
  // Cells with |value| >= truncation are "truncated" (values beyond it are
  // clamped to +-truncation, as a TSDF would store them). Infinity: none.
  double truncation = std::numeric_limits<double>::infinity();
  bool keep_truncated = true;     // false drops every truncated cell
  int thin_truncated_stride = 1;  // keep a truncated cell only when each index i, j[, k] is a multiple
  double noise_std = 0.05;        // sigma_i of every kept cell, in the grid's value units (> 0)
};

// What grid_to_training (and render_tsdf) kept, so callers can say which thinning was applied.
struct GridSelection {
  Eigen::Index cells = 0, truncated = 0, kept = 0, kept_truncated = 0;
};

gp::TrainingData grid_to_training(const Grid& grid, const GridTrainingOptions& options,
                                  GridSelection* selection = nullptr);

// True when a truncated cell at integer index `index` survives thinning with `stride` (>= 1).
bool survives_thinning(const Eigen::VectorXi& index, int stride);

}  // namespace gpis::inputs
