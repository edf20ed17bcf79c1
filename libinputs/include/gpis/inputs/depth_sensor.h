#pragma once
// A simulated single-view depth sensor (the setting of the paper's Fig. 1):
// rays from one camera pose, sphere-traced on the object's exact SDF to the
// first surface hit. What the view yields:
//
//  - Surface points. The true hit moved along its ray by eps ~ N(0, sigma(z)^2),
//    with the Kinect-like model sigma(z) = sigma0 + depth_coeff * z^2, z the depth
//    along the optical axis (Nguyen et al. 2012 fit sigma_z ~ 1.2 mm + 1.9 mm/m^2
//    (z - 0.4 m)^2). Each gets the observation f = 0 with noise variance sigma(z)^2.
//    That is conservative: f is 1-Lipschitz, so the displaced point has
//    |f| <= |eps|, and the variance of f there is sigma^2 (d . n)^2 <= sigma^2.
//  - Free-space points, `free_space_samples` per ray that hits, at random depths
//    in [t_hit - free_space_range, t_hit - margin] (margin = min(3 sigma,
//    range / 4)); every point of a ray before its first hit is outside, so the
//    true f there is > 0. The value assigned is what the sensor itself can
//    compute: d_obs = the distance to the nearest observed surface point of
//    this view, capped at free_space_truncation. d_obs is an upper bound of the
//    true SDF up to the surface noise (true f(x) <= d_obs(x) + |eps|), exact when
//    the nearest surface point is a visible one; the hidden side may be closer,
//    so the noise standard deviation is inflated: sigma_free = sigma(z_hit) +
//    free_space_relative_noise * d_obs.
//  - Optionally (interior_samples > 0), the projective TSDF's band behind each hit:
//    points at depths in [margin, interior_range] behind the observed hit, with
//    f = -d_obs (d_obs as above, capped at the depth behind the hit) and the same
//    inflated noise. This assumes the object is at least interior_range thick
//    along each ray (the mug's wall is 15 mm; the default band is 1 cm in 3-D).
//  - Nothing further behind a surface hit, so the occluded side stays uncertain.
//
// Several views (views > 1): cameras at `position` rotated about the vertical
// axis through `look_at` (z in 3-D; in 2-D, in the plane) by 360/views degrees
// each, all looking at `look_at`, traced in order with one random stream; d_obs
// is the distance to the nearest observed surface point of all the views.
//  - Optionally, observed normals: the true outward normal at the hit plus
//    N(0, normal_noise_std^2) per component, renormalised; as gradient
//    observations of f when normals_as_gradients (variance normal_noise_std^2).
//
// Geometry. 2-D: `num_rays` rays fanned evenly over `fov_deg` around the axis
// from `position` towards `look_at`. 3-D: a pinhole camera with an image of
// image_width x image_height pixels (one ray through each pixel centre),
// horizontal field of view fov_deg, `up` fixing the roll.
// Deterministic for a seed. A pose whose rays all miss throws gpis::Error
// (Input) "camera sees nothing ...".
#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "gpis/gp/training_data.h"

namespace gpis::inputs {

struct DepthSensorOptions {
  Eigen::VectorXd position;  // camera centre (dim); empty: default_depth_camera(object)
  Eigen::VectorXd look_at;   // a point on the optical axis; empty: the object's centre
  Eigen::VectorXd up;        // 3-D only; empty: +z (+y when the axis is along z)
  double fov_deg = 60.0;     // 2-D fan angle, 3-D horizontal field of view (0 < fov < 180)
  int num_rays = 64;         // 2-D
  int image_width = 64, image_height = 48;  // 3-D
  // Noise model sigma(z) = sigma0 + depth_coeff z^2. Negative: the frame's default
  // (2-D grid units: 0.02 and 1e-4 per unit, so 0.11 at depth 30; 3-D metres:
  // 1.2e-3 and 1.9e-3 per metre, the Kinect fit without its 0.4 m offset).
  double sigma0 = -1.0, depth_coeff = -1.0;
  double max_depth = -1.0;   // negative: the distance to the farthest workspace corner
  int free_space_samples = 2;               // per ray that hits (0: none)
  double free_space_range = -1.0;           // negative: 3 grid units (2-D), 0.05 m (3-D)
  double free_space_truncation = -1.0;      // cap of d_obs; negative: same as free_space_range
  double free_space_relative_noise = 0.25;  // sigma_free = sigma(z_hit) + this * d_obs
  int interior_samples = 0;       // per hit, behind it (0: none)
  double interior_range = -1.0;   // negative: 0.5 grid units (2-D), 0.01 m (3-D)
  int views = 1;                  // cameras around the object (>= 1)
  // d_obs as the distance to the nearest observed point's tangent plane (its observed normal),
  // |(x - s) . n_s|, instead of to the point: the point overestimates the distance near the
  // surface by up to the pixel spacing (1 cm at 0.6 m for 64 pixels over 60 degrees), which
  // biases the surface inwards. No longer an upper bound of f near edges and corners.
  bool point_to_plane = false;
  bool normals_as_gradients = false;
  double normal_noise_std = 0.05;
  std::uint64_t seed = 1;
};

// The interior band and views the pipeline renders a bundled object's depth views with: one
// interior sample per hit at the default range, the frame's other defaults.
DepthSensorOptions fused_depth_views(int views, std::uint64_t seed);

struct DepthView {
  gp::TrainingData data;            // surface points (f = 0) first, then free-space, then interior points
  Eigen::Index num_rays = 0, num_surface = 0, num_free = 0, num_interior = 0;
  Eigen::MatrixXd true_hits;        // dim x num_surface: noise-free ray hits
  Eigen::MatrixXd normals;          // dim x num_surface: observed unit normals
  Eigen::VectorXd depths;           // num_surface: z of each true hit (along the optical axis)
  Eigen::VectorXd surface_sigma;    // num_surface: sigma(z)
  Eigen::VectorXi free_ray;         // num_free: index (among surface points) of each free point's ray
  Eigen::VectorXi interior_ray;     // num_interior: the same for the interior points
  Eigen::VectorXi surface_camera;   // num_surface: the view (column of camera_positions) of each hit
  Eigen::MatrixXd camera_positions; // dim x views
  Eigen::VectorXd camera_position;  // the first view's pose
  Eigen::VectorXd camera_direction; // its unit optical axis
};

DepthView simulate_depth_view(const std::string& object, const DepthSensorOptions& options = {});

// The default camera centre: just outside the workspace, close enough that the
// object fills much of a 60-degree view. 2-D (13, -8), below the object;
// 3-D (0.5, -0.1, 0.85) m, in front (-y) and above (+z).
Eigen::VectorXd default_depth_camera(const std::string& object);

}  // namespace gpis::inputs
