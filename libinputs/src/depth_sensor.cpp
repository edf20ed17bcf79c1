// Simulated single-view depth sensor (depth_sensor.h).
#include "gpis/inputs/depth_sensor.h"

#include <Eigen/Geometry>
#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <sstream>
#include <vector>

#include "gpis/error.h"
#include "shapes.h"

namespace gpis::inputs {
namespace {

constexpr double kPi = 3.14159265358979323846;
using detail::Vec3;

std::string point_text(const Eigen::VectorXd& p) {
  std::ostringstream s;
  s << "(";
  for (Eigen::Index i = 0; i < p.size(); ++i) s << (i ? ", " : "") << p(i);
  s << ")";
  return s.str();
}

// Column j of the dim x n matrix M from the first M.rows() entries of v.
void put_column(Eigen::MatrixXd& M, Eigen::Index j, const Vec3& v) {
  for (Eigen::Index d = 0; d < M.rows(); ++d) M(d, j) = v(d);
}

struct Ray {
  Vec3 dir;           // unit
  double cos_axis;    // dir . optical axis, converts ray length to depth z
};

std::vector<Ray> make_rays(int dim, const Vec3& axis, const Vec3& up_hint, const DepthSensorOptions& o) {
  std::vector<Ray> rays;
  const double half = 0.5 * o.fov_deg * kPi / 180.0;
  if (dim == 2) {
    for (int i = 0; i < o.num_rays; ++i) {
      const double phi = -half + 2.0 * half * (i + 0.5) / o.num_rays;
      const Vec3 d(std::cos(phi) * axis.x() - std::sin(phi) * axis.y(),
                   std::sin(phi) * axis.x() + std::cos(phi) * axis.y(), 0.0);
      rays.push_back({d, std::cos(phi)});
    }
    return rays;
  }
  const Vec3 right = axis.cross(up_hint).normalized();
  const Vec3 up = right.cross(axis);
  const double focal = 0.5 * o.image_width / std::tan(half);  // pixels
  for (int r = 0; r < o.image_height; ++r) {
    for (int c = 0; c < o.image_width; ++c) {
      const double u = c + 0.5 - 0.5 * o.image_width, v = r + 0.5 - 0.5 * o.image_height;
      const Vec3 d = (focal * axis + u * right - v * up).normalized();
      rays.push_back({d, d.dot(axis)});
    }
  }
  return rays;
}

}  // namespace

Eigen::VectorXd default_depth_camera(const std::string& object) {
  const ObjectInfo& info = find_object(object);
  return detail::default_camera_position(info, info.dim == 2 ? 0.375 : 0.1, 0.35);
}

DepthSensorOptions fused_depth_views(int views, std::uint64_t seed) {
  DepthSensorOptions o;
  o.views = views;
  o.interior_samples = 1;
  o.point_to_plane = true;
  o.seed = seed;
  return o;
}

DepthView simulate_depth_view(const std::string& object, const DepthSensorOptions& options) {
  const detail::Shape& shape = detail::shape(object);
  const ObjectInfo& info = shape.info;
  const int dim = info.dim;
  const double extent = detail::workspace_extent(info);

  // ---- options and defaults
  if (!(options.fov_deg > 0.0 && options.fov_deg < 180.0)) throw usage_error("fov_deg must be in (0, 180)");
  if (dim == 2 && options.num_rays < 1) throw usage_error("num_rays must be >= 1");
  if (dim == 3 && (options.image_width < 1 || options.image_height < 1)) {
    throw usage_error("image_width and image_height must be >= 1");
  }
  if (options.free_space_samples < 0) throw usage_error("free_space_samples must be >= 0");
  if (options.interior_samples < 0) throw usage_error("interior_samples must be >= 0");
  if (options.views < 1 || options.views > 64)
    throw usage_error("views must be in 1..64, got " + std::to_string(options.views));
  if (!(options.normal_noise_std > 0.0)) throw usage_error("normal_noise_std must be > 0");
  if (!(options.free_space_relative_noise >= 0.0)) throw usage_error("free_space_relative_noise must be >= 0");
  const Eigen::VectorXd position = options.position.size() ? options.position : default_depth_camera(object);
  const Eigen::VectorXd look_at = options.look_at.size() ? options.look_at : info.center;
  if (position.size() != dim || look_at.size() != dim || !position.allFinite() || !look_at.allFinite()) {
    throw usage_error("camera position and look-at point must have " + std::to_string(dim) + " finite coordinates");
  }
  Vec3 first = Vec3::Zero(), target = Vec3::Zero();
  first.head(dim) = position;
  target.head(dim) = look_at;
  if ((target - first).norm() < 1e-12 * extent) throw usage_error("camera look-at point equals its position");
  if (dim == 3 && options.up.size() && (options.up.size() != 3 || !options.up.allFinite()))
    throw usage_error("camera up must have 3 coordinates");
  const double sigma0 = options.sigma0 >= 0.0 ? options.sigma0 : (dim == 2 ? 0.02 : 1.2e-3);
  const double k = options.depth_coeff >= 0.0 ? options.depth_coeff : (dim == 2 ? 1e-4 : 1.9e-3);
  if (!(sigma0 > 0.0 || k > 0.0)) throw usage_error("sigma0 and depth_coeff cannot both be 0 (noise must be > 0)");
  const double range = options.free_space_range > 0.0 ? options.free_space_range : (dim == 2 ? 3.0 : 0.05);
  const double cap = options.free_space_truncation > 0.0 ? options.free_space_truncation : range;
  const double interior_range = options.interior_range > 0.0 ? options.interior_range : (dim == 2 ? 0.5 : 0.01);

  // ---- the cameras: the first pose turned about the vertical through look_at (z; 2-D: the plane)
  std::vector<Vec3> cameras;
  for (int v = 0; v < options.views; ++v) {
    const double angle = 2.0 * kPi * v / options.views;
    const Eigen::AngleAxisd turn(angle, Vec3::UnitZ());
    cameras.push_back(target + turn * (first - target));
  }

  // ---- trace, then the surface points with their noise along the ray (one random stream: per
  // view, per hit, the depth noise, the normal noise, the free-space depths, the interior depths)
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Vec3> observed, hits, normals, ray_dirs;
  std::vector<double> depths, sigmas;
  std::vector<int> hit_camera;
  struct Sample {
    double t;   // along the ray from its camera
    int owner;  // its surface point
  };
  std::vector<Sample> free_samples, interior_samples;
  DepthView view;
  view.camera_positions.resize(dim, options.views);
  const double eps = 1e-9 * extent;
  for (int v = 0; v < options.views; ++v) {
    const Vec3& o = cameras[static_cast<std::size_t>(v)];
    const Eigen::VectorXd o_d = o.head(dim);
    const std::string pose = options.views > 1 ? "camera " + std::to_string(v + 1) + " of " +
                                                     std::to_string(options.views) + " at " + point_text(o_d)
                                               : "camera position " + point_text(o_d);
    if (!(shape.sdf(o, nullptr) > 0.0)) throw input_error(pose + " is inside the object '" + object + "'");
    const Vec3 axis = (target - o).normalized();
    Vec3 up_hint = Vec3::UnitZ();
    if (dim == 3) {
      if (options.up.size()) {
        up_hint = options.up;
      } else if (std::abs(axis.z()) > 0.99) {
        up_hint = Vec3::UnitY();
      }
      if (axis.cross(up_hint).norm() < 1e-9) throw usage_error("camera up is parallel to the viewing direction");
    }
    double max_depth = options.max_depth;
    if (!(max_depth > 0.0)) {
      max_depth = 0.0;
      for (int corner = 0; corner < (1 << dim); ++corner) {
        Vec3 c = Vec3::Zero();
        for (int d = 0; d < dim; ++d) c(d) = (corner >> d & 1) ? info.workspace_upper(d) : info.workspace_lower(d);
        max_depth = std::max(max_depth, (c - o).norm());
      }
    }
    put_column(view.camera_positions, v, o);
    if (v == 0) {
      view.camera_position = o_d;
      view.camera_direction = axis.head(dim);
    }
    const std::vector<Ray> rays = make_rays(dim, axis, up_hint, options);
    view.num_rays += static_cast<Eigen::Index>(rays.size());
    const std::size_t before = hits.size();
    for (const Ray& ray : rays) {
      const double t = detail::sphere_trace(shape, o, ray.dir, max_depth, eps);
      if (!std::isfinite(t)) continue;
      const Vec3 hit = o + t * ray.dir;
      Vec3 g;
      shape.sdf(hit, &g);
      const double z = t * ray.cos_axis;
      const double sigma = sigma0 + k * z * z;
      const int owner = static_cast<int>(hits.size());
      hits.push_back(hit);
      depths.push_back(z);
      sigmas.push_back(sigma);
      ray_dirs.push_back(ray.dir);
      hit_camera.push_back(v);
      observed.push_back(hit + sigma * normal(rng) * ray.dir);
      Vec3 n = g;  // z = 0 in 2-D, and stays 0
      for (int d = 0; d < dim; ++d) n(d) += options.normal_noise_std * normal(rng);
      normals.push_back(n.normalized());
      const double margin = std::min(3.0 * sigma, 0.25 * range);
      for (int s = 0; s < options.free_space_samples; ++s) {
        const double tf = t - margin - uniform(rng) * (range - margin);
        if (tf > 0.0) free_samples.push_back({tf, owner});
      }
      const double inner_margin = std::min(3.0 * sigma, 0.25 * interior_range);
      for (int s = 0; s < options.interior_samples; ++s)
        interior_samples.push_back({t + inner_margin + uniform(rng) * (interior_range - inner_margin), owner});
    }
    if (hits.size() == before) {
      throw input_error("camera sees nothing: none of the " + std::to_string(rays.size()) + " rays from " +
                        point_text(o_d) + " towards " + point_text(look_at) + " (field of view " +
                        std::to_string(options.fov_deg) + " deg) hits the object '" + object + "' within depth " +
                        std::to_string(max_depth) + " (expected a pose that looks at the object)");
    }
  }

  const auto m = static_cast<Eigen::Index>(hits.size());
  view.num_surface = m;
  view.true_hits.resize(dim, m);
  view.normals.resize(dim, m);
  view.depths.resize(m);
  view.surface_sigma.resize(m);
  view.surface_camera.resize(m);
  Eigen::MatrixXd observed_cols(dim, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const auto u = static_cast<std::size_t>(i);
    put_column(view.true_hits, i, hits[u]);
    put_column(view.normals, i, normals[u]);
    put_column(observed_cols, i, observed[u]);
    view.depths(i) = depths[u];
    view.surface_sigma(i) = sigmas[u];
    view.surface_camera(i) = hit_camera[u];
  }

  // ---- free-space and interior values: distance to the nearest observed surface point (nanoflann
  // k-d tree over all the views), capped; interior points also at their depth behind the hit
  const auto nf = static_cast<Eigen::Index>(free_samples.size());
  const auto ni = static_cast<Eigen::Index>(interior_samples.size());
  view.num_free = nf;
  view.num_interior = ni;
  view.free_ray.resize(nf);
  view.interior_ray.resize(ni);
  const Eigen::MatrixXd observed_rows = observed_cols.transpose();  // one point per row
  using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixXd>;
  const Tree tree(dim, std::cref(observed_rows), 10);

  gp::TrainingData& data = view.data;
  data.dim = dim;
  data.X.resize(dim, m + nf + ni);
  data.y.resize(m + nf + ni);
  data.noise_var.resize(m + nf + ni);
  data.X.leftCols(m) = observed_cols;
  data.y.head(m).setZero();
  data.noise_var.head(m) = view.surface_sigma.array().square();
  const auto add = [&](Eigen::Index column, const Sample& sample, double sign, double limit) {
    const auto owner = static_cast<std::size_t>(sample.owner);
    const Vec3 p = cameras[static_cast<std::size_t>(hit_camera[owner])] + sample.t * ray_dirs[owner];
    Eigen::Index nearest = 0;
    double dist2 = 0.0;
    tree.query(p.data(), 1, &nearest, &dist2);
    double distance = std::sqrt(dist2);
    if (options.point_to_plane) {
      const auto s = static_cast<std::size_t>(nearest);
      distance = std::abs((p - observed[s]).dot(normals[s]));
    }
    const double value = std::min(distance, limit);
    const double sigma = sigmas[owner] + options.free_space_relative_noise * value;
    put_column(data.X, column, p);
    data.y(column) = sign * value;
    data.noise_var(column) = sigma * sigma;
  };
  for (Eigen::Index j = 0; j < nf; ++j) {
    const Sample& sample = free_samples[static_cast<std::size_t>(j)];
    add(m + j, sample, 1.0, cap);
    view.free_ray(j) = sample.owner;
  }
  for (Eigen::Index j = 0; j < ni; ++j) {
    const Sample& sample = interior_samples[static_cast<std::size_t>(j)];
    const double behind = sample.t - (hits[static_cast<std::size_t>(sample.owner)] -
                                      cameras[static_cast<std::size_t>(hit_camera[static_cast<std::size_t>(sample.owner)])])
                                         .norm();
    add(m + nf + j, sample, -1.0, std::min(cap, behind));
    view.interior_ray(j) = sample.owner;
  }
  if (options.normals_as_gradients) {
    data.grad_X = observed_cols;
    data.grad = view.normals;
    data.grad_noise_var = Eigen::VectorXd::Constant(m, options.normal_noise_std * options.normal_noise_std);
  } else {
    data.grad_X.resize(dim, 0);
    data.grad.resize(dim, 0);
    data.grad_noise_var.resize(0);
  }
  data.validate("depth view of '" + object + "'");
  return view;
}

}  // namespace gpis::inputs
