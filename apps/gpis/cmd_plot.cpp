// `gpis plot`: draw a fitted GPIS with gnuplot (the paper's Fig. 2 for 2-D
// models; a slice plus the zero level set as a PLY mesh for 3-D models).
// `gpis cloud`: turn a point cloud or a triangle mesh into a training CSV.
#ifdef GPIS_HAVE_INPUTS

#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

#include "command.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/gp/model_io.h"
#include "gpis/inputs/mesh.h"
#include "gpis/inputs/plot.h"
#include "gpis/inputs/point_cloud.h"

namespace gpis::app {
namespace {

struct PlotArgs {
  std::string model, out, slice, mesh, title;
  int resolution = 0;
  int mesh_resolution = 40;
  std::vector<double> box;
  double band = 2.0;
};

int run_plot(const PlotArgs& a) {
  // Parse everything before the (slow) model load and drawing.
  inputs::PlotOptions o;
  o.resolution = a.resolution;
  o.band_sigmas = a.band;
  o.title = a.title;
  if (!a.slice.empty()) {
    const auto eq = a.slice.find('=');
    const std::string axis = a.slice.substr(0, eq == std::string::npos ? 0 : eq);
    if (eq == std::string::npos || (axis != "x" && axis != "y" && axis != "z")) {
      throw usage_error("--slice: '" + a.slice + "' (expected x=VALUE, y=VALUE or z=VALUE)");
    }
    char* end = nullptr;
    const std::string value = a.slice.substr(eq + 1);
    o.slice_value = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0' || !std::isfinite(o.slice_value)) {
      throw usage_error("--slice: '" + value + "' is not a number (expected x=VALUE, y=VALUE or z=VALUE)");
    }
    o.slice_axis = axis[0] - 'x';
  }
  std::vector<std::string> warnings;
  gp::GaussianProcess gp = gp::load_model(a.model, &warnings);
  for (const auto& w : warnings) std::cerr << "gpis: warning: " << w << "\n";
  const int dim = gp.data().dim;
  if (!a.box.empty()) {
    if (static_cast<int>(a.box.size()) != 2 * dim) {
      throw usage_error("--box: " + std::to_string(a.box.size()) + " numbers (expected " + std::to_string(2 * dim) +
                        ": xmin,xmax,ymin,ymax" + (dim == 3 ? ",zmin,zmax)" : ")"));
    }
    o.lower.resize(dim);
    o.upper.resize(dim);
    for (int d = 0; d < dim; ++d) {
      o.lower(d) = a.box[static_cast<std::size_t>(2 * d)];
      o.upper(d) = a.box[static_cast<std::size_t>(2 * d + 1)];
    }
  }
  if (dim == 2 && (!a.slice.empty() || !a.mesh.empty())) {
    throw usage_error("--slice and --mesh are for 3-D models (this model is 2-D)");
  }
  if (o.resolution == 0) o.resolution = 100;
  // The mesh first: its output is whole or absent, like the picture's.
  if (!a.mesh.empty()) {
    Eigen::VectorXd lo = o.lower, hi = o.upper;
    if (lo.size() == 0) inputs::default_plot_box(gp, &lo, &hi);
    const inputs::TriangleMesh m = inputs::zero_level_mesh(gp, lo, hi, a.mesh_resolution);
    if (m.num_faces() == 0) throw numerical_error("--mesh: the posterior mean has no zero level set inside the box");
    const inputs::MeshTopology t = inputs::mesh_topology(m);
    inputs::write_mesh(a.mesh, m);
    std::cout << "gpis plot: wrote the zero level set (" << m.num_vertices() << " vertices, " << m.num_faces()
              << " triangles, " << (t.closed() ? "closed" : std::to_string(t.boundary_edges) + " boundary edges at the box")
              << ") to " << a.mesh;
    const bool ply = inputs::mesh_format_from_path(a.mesh) == inputs::MeshFormat::Ply;
    if (ply && m.quality.size() > 0)
      std::cout << ", with the posterior sigma per vertex as the property 'quality' (" << m.quality.minCoeff()
                << " to " << m.quality.maxCoeff() << ")";
    else
      std::cout << " (the posterior sigma per vertex is written to .ply only)";
    std::cout << "\n";
  }
  const inputs::PlotSummary s = inputs::plot_gpis(gp, a.out, o);
  std::cout << "gpis plot: wrote " << a.out << " (" << s.grid_points << " grid points, " << s.samples_drawn
            << " samples, max sd " << s.max_sd << ")\n";
  return 0;
}

struct CloudArgs {
  std::string in, out, normals = "offset", orient = "tree";
  double voxel = 0.0, offset = -1.0, noise = -1.0, gradient_noise = 0.1;
  bool keep_all = false;
  long samples = 0;
  std::uint64_t seed = 1;
  std::vector<double> viewpoint;
  int neighbours = 12;
};

int run_cloud(const CloudArgs& a) {
  if (a.keep_all && a.voxel > 0.0) throw usage_error("--keep-all and --voxel exclude each other");
  if (a.voxel < 0.0) throw usage_error("--voxel must be >= 0");
  inputs::CloudTrainingOptions o;
  if (a.normals == "offset") o.normal_use = inputs::CloudTrainingOptions::NormalUse::OffSurface;
  else if (a.normals == "gradients") o.normal_use = inputs::CloudTrainingOptions::NormalUse::Gradients;
  else if (a.normals == "none") o.normal_use = inputs::CloudTrainingOptions::NormalUse::SurfaceOnly;
  else throw usage_error("--normals: '" + a.normals + "' (expected offset, gradients or none)");
  if (a.orient == "view") {
    if (a.viewpoint.empty()) throw usage_error("--orient view needs --viewpoint x,y[,z]");
    o.estimation.orientation = inputs::NormalEstimationOptions::Orientation::Viewpoint;
    o.estimation.viewpoint = Eigen::Map<const Eigen::VectorXd>(a.viewpoint.data(), static_cast<Eigen::Index>(a.viewpoint.size()));
  } else if (a.orient != "tree") {
    throw usage_error("--orient: '" + a.orient + "' (expected tree or view)");
  }
  o.estimation.neighbours = a.neighbours;
  o.voxel_size = a.keep_all ? 0.0 : a.voxel;
  o.offset = a.offset;
  o.surface_noise_std = a.noise;
  o.gradient_noise_std = a.gradient_noise;

  inputs::PointCloud cloud;
  std::string source;
  bool is_mesh = false;
  try {
    (void)inputs::cloud_format_from_path(a.in);
  } catch (const Error&) {
    is_mesh = true;
  }
  const bool ply = a.in.size() >= 4 && a.in.substr(a.in.size() - 4) == ".ply";
  if (a.samples > 0 || is_mesh) {
    if (a.samples <= 0) throw usage_error("--samples N is needed to sample a mesh's surface");
    if (!ply && !is_mesh) throw usage_error("--samples: '" + a.in + "' is a point cloud format (expected .obj, .stl or .ply)");
    const inputs::TriangleMesh m = inputs::read_mesh(a.in);
    cloud = inputs::sample_mesh_surface(m, a.samples, a.seed);
    source = std::to_string(a.samples) + " surface samples of the mesh " + a.in;
  } else {
    cloud = inputs::read_point_cloud(a.in);
    source = a.in;
  }
  if (!a.viewpoint.empty() && static_cast<int>(a.viewpoint.size()) != cloud.dim) {
    throw usage_error("--viewpoint: " + std::to_string(a.viewpoint.size()) + " coordinates for a " + std::to_string(cloud.dim) + "-D cloud");
  }
  inputs::CloudTrainingReport report;
  const gp::TrainingData d = inputs::cloud_to_training(cloud, o, &report);
  gp::AtomicFile file(a.out);
  std::ostream& out = file.stream();
  out.precision(std::numeric_limits<double>::max_digits10);
  out << "# gpis cloud --in " << a.in << ": " << source << "; " << report.summary() << "; noise = variance of f\n";
  const int dim = d.dim;
  const char* axes[] = {"x", "y", "z"};
  const char* naxes[] = {"nx", "ny", "nz"};
  const bool gradients = d.num_gradients() > 0;
  for (int k = 0; k < dim; ++k) out << axes[k] << ",";
  out << "f,noise";
  if (gradients) {
    for (int k = 0; k < dim; ++k) out << "," << naxes[k];
  }
  out << "\n";
  for (Eigen::Index j = 0; j < d.num_values(); ++j) {
    for (int k = 0; k < dim; ++k) out << d.X(k, j) << ",";
    out << d.y(j) << "," << d.noise_var(j);
    // Gradient observations sit at the surface points, which come first.
    if (gradients) {
      for (int k = 0; k < dim; ++k) out << "," << (j < d.num_gradients() ? d.grad(k, j) : 0.0);
    }
    out << "\n";
  }
  file.commit();
  std::cout << "gpis cloud: wrote " << d.num_values() << " rows to " << a.out << ": " << report.summary() << "\n";
  return 0;
}

const CommandRegistration plot_registration{
    "plot",
    "Draw a fitted GPIS with gnuplot: samples, the mean's zero level set and the +-2 sd band (2-D, the paper's "
    "Fig. 2); a slice and a marching-tetrahedra PLY mesh of the zero level set (3-D)",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<PlotArgs>();
      sub.add_option("--model", a->model, "Model file written by `gpis fit`")->required();
      sub.add_option("--out", a->out, "Image, .png or .svg (written whole or not at all)")->required();
      sub.add_option("--resolution", a->resolution, "Grid nodes per axis of the picture (default 100)");
      sub.add_option("--slice", a->slice, "3-D: the plane drawn, x=VALUE, y=VALUE or z=VALUE (default: z through the box's middle)");
      sub.add_option("--mesh", a->mesh, "3-D: also write the mean's zero level set as a mesh (.ply, .obj or .stl; .ply carries the posterior sigma per vertex as 'quality')");
      sub.add_option("--mesh-resolution", a->mesh_resolution, "3-D: grid nodes per axis for --mesh")->capture_default_str();
      sub.add_option("--box", a->box, "Region drawn: xmin,xmax,ymin,ymax[,zmin,zmax] (default: the samples' box + 5%)")->delimiter(',');
      sub.add_option("--band", a->band, "Width of the band in posterior standard deviations")->capture_default_str();
      sub.add_option("--title", a->title, "Title (default: names the kernel and the data)");
      return [a]() { return run_plot(*a); };
    }};

const CommandRegistration cloud_registration{
    "cloud",
    "Turn an oriented point cloud (PLY, PCD, XYZ/CSV) or a mesh's surface samples (OBJ, STL, PLY) into a training CSV",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<CloudArgs>();
      sub.add_option("--in", a->in, "Point cloud (.ply .pcd .xyz .csv .txt .pts) or mesh (.obj .stl, or .ply with --samples)")->required();
      sub.add_option("--out", a->out, "Training CSV (x,y[,z],f,noise[,nx,ny[,nz]]; written whole or not at all)")->required();
      sub.add_option("--normals", a->normals,
                     "offset: f = +-eps at p +- eps n (Carr et al.); gradients: normals as gradient observations; none")
          ->capture_default_str();
      sub.add_option("--voxel", a->voxel, "Voxel-grid downsampling with this voxel size (0: keep every point)")->capture_default_str();
      sub.add_flag("--keep-all", a->keep_all, "Keep every point (no downsampling; the default)");
      sub.add_option("--offset", a->offset, "eps of the off-surface points (default: 1% of the bounding-box diagonal)");
      sub.add_option("--noise", a->noise, "Noise sd of f at the points (default: 0.1% of the bounding-box diagonal)");
      sub.add_option("--gradient-noise", a->gradient_noise, "Noise sd per normal component (gradients)")->capture_default_str();
      sub.add_option("--orient", a->orient, "Estimated normals: tree (Hoppe et al. spanning tree) or view (--viewpoint)")
          ->capture_default_str();
      sub.add_option("--viewpoint", a->viewpoint, "Sensor position x,y[,z] for --orient view")->delimiter(',');
      sub.add_option("--neighbours", a->neighbours, "k nearest neighbours for normal estimation")->capture_default_str();
      sub.add_option("--samples", a->samples, "Mesh input: surface samples to draw (area-weighted)");
      sub.add_option("--seed", a->seed, "Random seed for --samples")->capture_default_str();
      return [a]() { return run_cloud(*a); };
    }};

}  // namespace
}  // namespace gpis::app

#endif  // GPIS_HAVE_INPUTS
