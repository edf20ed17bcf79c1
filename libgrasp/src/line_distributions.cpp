#include "gpis/grasp/line_distributions.h"

#include <string>

#include "gpis/error.h"
#include "gpis/grasp/first_contact_normals.h"
#include "gpis/grasp/monte_carlo.h"

namespace gpis::grasp {

Eigen::VectorXd with_miss_bin(const Eigen::VectorXd& probability, double p_miss) {
  Eigen::VectorXd out(probability.size() + 1);
  out.head(probability.size()) = probability;
  out(probability.size()) = p_miss;
  return out;
}

ContactOptions normal_pass_options(const LineDistributionOptions& options, int dim) {
  if (options.normal_points_per_shift < 0 || options.normal_points_per_shift_3d < 0)
    throw usage_error("line distributions: normal_points_per_shift(_3d) must be >= 0");
  if (!(options.normal_tv_tolerance >= 0.0) || !(options.normal_tv_tolerance_3d >= 0.0))
    throw usage_error("line distributions: normal_tv_tolerance(_3d) must be >= 0");
  ContactOptions normal_options = options.contact;
  const std::int64_t points = dim == 3 ? options.normal_points_per_shift_3d : options.normal_points_per_shift;
  if (points > 0) normal_options.points_per_shift = points;
  normal_options.tv_tolerance = dim == 3 ? options.normal_tv_tolerance_3d : options.normal_tv_tolerance;
  normal_options.max_points_per_shift = options.normal_max_points_per_shift;
  return normal_options;
}

LineDistributions line_distributions(const gp::GaussianProcess& gp, const LineOfAction& line,
                                     const Workspace& workspace,
                                     const LineDistributionOptions& options) {
  if (!gp.fitted()) throw usage_error("line distributions: the GP is not fitted");
  if (workspace.dim() != gp.data().dim)
    throw usage_error("line distributions: workspace is " + std::to_string(workspace.dim()) +
                      "-D, the GP " + std::to_string(gp.data().dim) + "-D");
  LineDistributions out;
  out.line = discretise_by_count(workspace, line, options.T);  // validates the line and T
  out.joint = gp.predict_joint(out.line.points, true);          // eq. 9
  const Eigen::VectorXd var = out.joint.cov.diagonal().head(out.line.size());
  out.min_f_variance = var.minCoeff();
  out.max_f_variance = var.maxCoeff();

  DirectionBins bins;
  bins.dim = workspace.dim();
  bins.n_angle = options.angle_bins;
  bins.n_polar = options.polar_bins;
  bins.n_azimuth = options.azimuth_bins;
  bins.validate();
  out.bins = bins;

  FirstContactGradients fc;
  const bool conditional = options.contact.method == ContactMethod::Conditional;
  FirstContactNormals conditional_normals;
  if (options.normal_model == NormalModel::FirstCrossing && conditional) {
    // 3b from the conditional pass over f (lower rank); the normals from the conditional
    // pass over (f, grad f), exact given the lattice point (first_contact_normals.h).
    out.contact = first_contact_distribution(out.joint, options.contact);
    const ContactOptions normal_options = normal_pass_options(options, bins.dim);
    if (out.contact.resolved_probability().sum() > 0.0) {
      conditional_normals = conditional_first_contact_normals(out.joint, bins, normal_options);
      out.normal_pass = normal_pass_report(conditional_normals);
    }
  } else if (options.normal_model == NormalModel::FirstCrossing) {
    fc = first_contact_gradients(out.joint, options.contact);
    out.contact = fc.contact;  // same pass: the weights match the gradients
    // Error-controlled 3b on top, if asked (the normals keep the line-order pass's own weights).
    if (options.contact.abs_tolerance > 0.0) out.contact = first_contact_distribution(out.joint, options.contact);
  } else {
    out.contact = first_contact_distribution(out.joint, options.contact);
  }
  if (options.paper_formula) {
    out.paper = paper_contact_distribution(out.joint, options.paper_mvn, options.contact);
    out.has_paper = true;
  }
  // A contact the estimator resolved (the unreached bins hold only a share of a bound).
  const Eigen::VectorXd resolved = out.contact.resolved_probability();
  out.has_contact = resolved.sum() > 0.0;
  if (!out.has_contact) return out;
  out.contact_parameters =
      contact_parameters(out.line.points, out.contact.probability, out.contact.p_miss);
  switch (options.normal_model) {
    case NormalModel::FirstCrossing:
      out.normals = conditional ? conditional_normals.normals : first_contact_normal_distribution(fc, bins);
      break;
    case NormalModel::OnZeroValue:
      out.normals = marginal_normal_distribution(out.joint, resolved, bins,
                                                 GradientConditioning::OnZeroValue);
      break;
    case NormalModel::Unconditioned:
      out.normals = marginal_normal_distribution(out.joint, resolved, bins,
                                                 GradientConditioning::Unconditioned);
      break;
  }
  if (out.normals.bin_mean.rowwise().sum().norm() > 1e-12) {
    out.normal_parameters = normal_parameters(out.normals);
    out.has_normal_parameters = true;
  }
  return out;
}

LineValidation validate_line_distributions(const LineDistributions& d, Eigen::Index samples,
                                           std::uint64_t seed) {
  MonteCarloOptions o;
  o.samples = samples;
  o.seed = seed;
  o.normals = true;
  const MonteCarloContact mc = monte_carlo_first_contact(d.joint, o);
  LineValidation v;
  v.samples = samples;
  v.seed = seed;
  v.mc_jitter = mc.jitter_added;
  v.mc_covariance_error = mc.covariance_error;
  v.contact_histogram = with_miss_bin(mc.contact_fraction, mc.p_miss);
  const Eigen::VectorXd exact = with_miss_bin(d.contact.probability, d.contact.p_miss);
  v.contact_exact = compare_distributions(exact, v.contact_histogram);
  if (d.has_paper)
    v.contact_paper =
        compare_distributions(with_miss_bin(d.paper.probability_with_miss, d.paper.p_miss), v.contact_histogram);
  v.has_contact = mc.normals.cols() > mc.zero_gradients;
  if (v.has_contact) {
    v.normal_histogram = histogram_directions(mc.normals, d.bins);
    // Zero columns (grad f = 0 exactly) are undefined normals: left out, as by the histogram.
    v.normal_mean = mc.normals.rowwise().sum() / static_cast<double>(mc.normals.cols() - mc.zero_gradients);
  }
  if (v.has_contact && d.has_contact) {
    v.normals = compare_distributions(d.normals.probability, v.normal_histogram);
    v.has_normals = true;
  }
  return v;
}

}  // namespace gpis::grasp
