#pragma once
// Pictures of a fitted GPIS, drawn by gnuplot (Debian gnuplot-nox: pngcairo and
// svg terminals). The posterior mean and standard deviation (eqs. 3-4) are
// evaluated on a grid, written with the training samples and a gnuplot script
// into a temporary directory, gnuplot is run and its exit status checked, and
// the image is written to its destination atomically (whole or not at all).
//
//  2-D (the paper's Fig. 2): the posterior standard deviation as a colour map,
//    the zero level set of the mean (solid), the +-2 sigma band (dashed: the
//    contours mean - 2 sd = 0, the outer edge, and mean + 2 sd = 0, the inner
//    edge), and the training samples marked inside / surface / outside.
//  3-D: the same picture on the plane `slice_axis` = `slice_value` (samples
//    within half their typical spacing, or one grid step, of the plane); zero_level_mesh() meshes the mean's
//    zero level set over the box by marching tetrahedra (for a PLY file).
//
// Errors: gpis::Error (Usage) for bad options or an unknown image extension,
// (Io) when gnuplot is missing, fails, or the image cannot be written.
#include <Eigen/Core>
#include <limits>
#include <string>

#include "gpis/gp/gaussian_process.h"
#include "gpis/inputs/mesh.h"

namespace gpis::inputs {

struct PlotOptions {
  int resolution = 100;     // grid nodes per axis of the picture
  Eigen::VectorXd lower, upper;  // the box drawn (dim); empty: the training inputs' box, padded 5% per side
  int slice_axis = 2;       // 3-D: 0, 1 or 2 (x, y, z)
  double slice_value = std::numeric_limits<double>::quiet_NaN();  // 3-D; NaN: the middle of the box
  double band_sigmas = 2.0; // the band mean +- band_sigmas sd
  std::string title;        // empty: a default naming the kernel
  int width = 900, height = 800;  // pixels (png) or points (svg)
};

struct PlotSummary {
  Eigen::Index grid_points = 0, samples_drawn = 0;
  double max_sd = 0.0;
  Eigen::VectorXd lower, upper;  // the box used
};

// Writes the picture to `out_path` (.png or .svg).
PlotSummary plot_gpis(const gp::GaussianProcess& gp, const std::string& out_path, const PlotOptions& options = {});

// The zero level set of the posterior mean over [lower, upper] (3-D GP), on a
// grid of `resolution` nodes per axis, as a triangle mesh (marching tetrahedra), with the
// posterior sigma at each vertex as its quality (written to PLY).
TriangleMesh zero_level_mesh(const gp::GaussianProcess& gp, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                             int resolution = 40);

// The box plot_gpis draws by default: the training inputs' bounding box padded by 5% of its size per side.
void default_plot_box(const gp::GaussianProcess& gp, Eigen::VectorXd* lower, Eigen::VectorXd* upper);

}  // namespace gpis::inputs
