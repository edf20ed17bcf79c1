// `gpis objects`: list the bundled objects. `gpis render`: render one of them to
// a training CSV, as a noisy TSDF grid (the paper's Fig. 2) or as a simulated
// single-view depth scan (Fig. 1).
//
// The CSV has the header x,y[,z],f,noise[,nx,ny[,nz]] and loads with `gpis fit`
// as it is: `noise` is the variance sigma_i^2 of f (the meaning the CSV reader
// gives the seed files' noise column); a zero normal means "no normal here"
// (truncated TSDF cells, free-space samples). A '#' line before the header
// records how the file was made.
#ifdef GPIS_HAVE_INPUTS

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/inputs/depth_sensor.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

namespace gpis::app {
namespace {


int run_objects(bool as_json) {
  const auto& all = inputs::bundled_objects();
  if (as_json) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& o : all) {
      out.push_back({{"name", o.name},
                     {"dim", o.dim},
                     {"description", o.description},
                     {"workspace_lower", to_std(o.workspace_lower)},
                     {"workspace_upper", to_std(o.workspace_upper)},
                     {"center", to_std(o.center)},
                     {"sdf_exact", o.sdf_exact}});
    }
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  for (const auto& o : all) std::cout << o.name << "\t" << o.dim << "-D\t" << o.description << "\n";
  return 0;
}

struct RenderArgs {
  std::string object, source = "tsdf", out;
  int resolution = 25;
  double noise = -1.0;  // tsdf: sigma per cell in grid cells (default 0.05); depth: sigma0 (frame default)
  bool noise_given = false;  // --noise was on the command line (then it must be > 0)
  double depth_coeff = -1.0;
  std::uint64_t seed = 1;
  double truncation = 1.0;
  bool drop_truncated = false;
  int thin = 1;
  std::vector<double> view, look_at;
  double fov = 60.0;
  int rays = 64;
  int free_samples = 2;
  int views = 1, interior_samples = 0;
  bool normals = false;
};

Eigen::VectorXd to_eigen(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

int run_render(const RenderArgs& a) {
  if (a.noise_given && !(a.noise > 0 && std::isfinite(a.noise)))
    throw usage_error("--noise: " + std::to_string(a.noise) + " (expected a finite value > 0)");
  if (a.resolution < 2)
    throw usage_error("--resolution: " + std::to_string(a.resolution) + " (expected >= 2)");
  const auto& info = inputs::find_object(a.object);
  const int dim = info.dim;
  for (const auto* v : {&a.view, &a.look_at}) {
    if (!v->empty() && static_cast<int>(v->size()) != dim) {
      throw usage_error("--view/--look-at: " + std::to_string(v->size()) + " coordinates for the " +
                        std::to_string(dim) + "-D object '" + a.object + "' (expected " + std::to_string(dim) + ")");
    }
  }
  if (a.out.empty()) throw usage_error("--out is required");

  Eigen::MatrixXd X, normals;
  Eigen::VectorXd y, noise_var;
  std::ostringstream made;
  made << "# gpis render --object " << a.object << " --source " << a.source << " --seed " << a.seed;
  std::string summary;
  if (a.source == "tsdf") {
    inputs::TsdfOptions o;
    o.resolution = a.resolution;
    if (a.noise >= 0.0) o.noise_std = a.noise;
    o.seed = a.seed;
    o.truncation = a.truncation;
    o.keep_truncated = !a.drop_truncated;
    o.thin_truncated_stride = a.thin;
    if (!a.view.empty()) {
      o.occlude = true;
      o.view_position = to_eigen(a.view);
    }
    const auto r = inputs::render_tsdf_full(a.object, o);
    X = r.data.X;
    y = r.data.y;
    noise_var = r.data.noise_var;
    normals = r.normals;
    made << " --resolution " << o.resolution << " --noise " << o.noise_std << " (grid cells) --truncation "
         << o.truncation << (o.keep_truncated ? "" : " --drop-truncated") << " --thin " << o.thin_truncated_stride
         << (o.occlude ? " (occluded from the view)" : "");
    summary = std::to_string(r.selection.kept) + " of " + std::to_string(r.selection.cells) + " TSDF nodes (" +
              std::to_string(r.selection.kept_truncated) + " of " + std::to_string(r.selection.truncated) +
              " truncated nodes kept)";
  } else if (a.source == "depth") {
    inputs::DepthSensorOptions o;
    if (!a.view.empty()) o.position = to_eigen(a.view);
    if (!a.look_at.empty()) o.look_at = to_eigen(a.look_at);
    o.fov_deg = a.fov;
    o.num_rays = a.rays;
    o.image_width = a.rays;
    o.image_height = std::max(1, a.rays * 3 / 4);
    o.sigma0 = a.noise;
    o.depth_coeff = a.depth_coeff;
    o.free_space_samples = a.free_samples;
    o.views = a.views;
    o.interior_samples = a.interior_samples;
    o.point_to_plane = a.views > 1 || a.interior_samples > 0;
    o.seed = a.seed;
    const auto v = inputs::simulate_depth_view(a.object, o);
    X = v.data.X;
    y = v.data.y;
    noise_var = v.data.noise_var;
    normals = Eigen::MatrixXd::Zero(dim, X.cols());
    normals.leftCols(v.num_surface) = v.normals;
    made << " camera " << v.camera_position.transpose() << " axis " << v.camera_direction.transpose() << " fov "
         << a.fov << " --views " << a.views << " --interior-samples " << a.interior_samples;
    summary = std::to_string(v.num_surface) + " surface points from " + std::to_string(v.num_rays) + " rays (" +
              std::to_string(a.views) + (a.views > 1 ? " views" : " view") + "), " + std::to_string(v.num_free) +
              " free-space points, " + std::to_string(v.num_interior) + " interior points";
  } else {
    throw usage_error("--source: '" + a.source + "' (expected tsdf or depth)");
  }

  gp::AtomicFile file(a.out);
  std::ostream& out = file.stream();
  out.precision(std::numeric_limits<double>::max_digits10);
  out << made.str() << "; noise = variance of f\n";
  const char* axes[] = {"x", "y", "z"};
  const char* naxes[] = {"nx", "ny", "nz"};
  for (int d = 0; d < dim; ++d) out << axes[d] << ",";
  out << "f,noise";
  if (a.normals) {
    for (int d = 0; d < dim; ++d) out << "," << naxes[d];
  }
  out << "\n";
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    for (int d = 0; d < dim; ++d) out << X(d, j) << ",";
    out << y(j) << "," << noise_var(j);
    if (a.normals) {
      for (int d = 0; d < dim; ++d) out << "," << normals(d, j);
    }
    out << "\n";
  }
  file.commit();
  std::cout << "gpis render: wrote " << X.cols() << " rows to " << a.out << ": " << summary << "\n";
  return 0;
}

const CommandRegistration objects_registration{
    "objects", "List the bundled objects (name, dimension, description)", [](CLI::App& sub) -> Action {
      auto as_json = std::make_shared<bool>(false);
      sub.add_flag("--json", *as_json, "Print a JSON array (name, dim, description, workspace, centre, exactness)");
      return [as_json]() { return run_objects(*as_json); };
    }};

const CommandRegistration render_registration{
    "render",
    "Render a bundled object to a training CSV: a noisy TSDF grid or a simulated depth view",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<RenderArgs>();
      sub.add_option("--object", a->object, "Bundled object (see `gpis objects`)")->required();
      sub.add_option("--source", a->source, "tsdf (a grid, like the seed objects) or depth (one depth-camera view)")
          ->capture_default_str();
      sub.add_option("--resolution", a->resolution, "tsdf: nodes per axis over the workspace")->capture_default_str();
      sub.add_option("--noise", a->noise,
                     "tsdf: per-node noise sigma in grid cells (default 0.05); depth: sigma0 of "
                     "sigma(z) = sigma0 + k z^2 in world units (default: 0.02 in 2-D, 1.2e-3 m in 3-D)")
          ->each([a](const std::string&) { a->noise_given = true; });
      sub.add_option("--depth-coeff", a->depth_coeff,
                     "depth: k of sigma(z) = sigma0 + k z^2 (default: 1e-4 in 2-D, 1.9e-3 /m in 3-D)");
      sub.add_option("--seed", a->seed, "Random seed (same seed, same file)")->capture_default_str();
      sub.add_option("--truncation", a->truncation, "tsdf: truncation in grid cells")->capture_default_str();
      sub.add_flag("--drop-truncated", a->drop_truncated, "tsdf: leave out the truncated nodes");
      sub.add_option("--thin", a->thin, "tsdf: keep every N-th truncated node along each axis")->capture_default_str();
      sub.add_option("--view", a->view,
                     "Camera position x,y[,z]. tsdf: keep only the nodes seen from it (like the seed "
                     "*_observed files); depth: the camera (default (13,-8) in 2-D, (0.5,-0.1,0.85) in 3-D)")
          ->delimiter(',');
      sub.add_option("--look-at", a->look_at, "depth: a point on the optical axis (default: the object's centre)")
          ->delimiter(',');
      sub.add_option("--fov", a->fov, "depth: field of view in degrees")->capture_default_str();
      sub.add_option("--rays", a->rays, "depth: rays (2-D), image width (3-D; height = 3/4 of it)")
          ->capture_default_str();
      sub.add_option("--free-samples", a->free_samples, "depth: free-space samples per ray")->capture_default_str();
      sub.add_option("--views", a->views,
                     "depth: cameras around the object, the --view camera turned about the vertical by 360/N "
                     "degrees each, fused into one file")
          ->capture_default_str();
      sub.add_option("--interior-samples", a->interior_samples,
                     "depth: points per hit in the 1 cm band behind it (2-D: 0.5 units), f = minus the distance "
                     "to the nearest observed tangent plane (assumes the object is that thick)")
          ->capture_default_str();
      sub.add_flag("--normals", a->normals, "Add normal columns nx,ny[,nz] (zero where there is no normal)");
      sub.add_option("--out", a->out, "Output CSV (written whole or not at all)")->required();
      return [a]() { return run_render(*a); };
    }};

}  // namespace
}  // namespace gpis::app

#endif  // GPIS_HAVE_INPUTS
