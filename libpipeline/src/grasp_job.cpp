#include "gpis/pipeline/grasp_job.h"

#include <algorithm>
#include <chrono>

#include "gpis/error.h"
#include "gpis/grasp/grasp.h"
#include "gpis/solvers/blas_threads.h"

namespace gpis::pipeline {
namespace {

using json = nlohmann::json;

std::vector<double> vec(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

json lipschitz_json(const grasp::LipschitzBoundResult& r) {
  return {{"bound", r.bound}, {"contact_bounds", r.contact_bounds}, {"lower_quality", r.lower_quality},
          {"quality_scale", r.quality_scale}, {"bound_scale", r.bound_scale},
          {"normalised_quality", r.normalised_quality}, {"normalised_bound", r.normalised_bound},
          {"normalised_lower_quality", r.normalised_lower_quality}};
}

}  // namespace

void GraspJobOptions::validate() const {
  if (samples < 0) throw usage_error("--samples must be >= 0");
  if (!(confidence > 0.0 && confidence < 1.0)) throw usage_error("--confidence must be in (0, 1)");
  if (threads < 0) throw usage_error("--threads must be >= 0 (0: one per core)");
}

GraspJobResult run_grasp_job(const FittedObject& object, const grasp::GraspSpec& spec, const GraspJobOptions& options,
                             const std::string& source, const std::function<void()>& before_monte_carlo) {
  options.validate();
  if (spec.dim() != object.workspace.dim())
    throw input_error(source + ": workspace: the grasp is " + std::to_string(spec.dim()) + "-D but the object is " +
                      std::to_string(object.workspace.dim()) + "-D");
  GraspJobResult r;
  const solvers::OpenMpThreads omp_threads(options.threads);
  const solvers::BlasThreads blas_threads(options.threads);
  const auto t0 = std::chrono::steady_clock::now();
  grasp::EvaluationOptions eo;
  eo.threads = options.threads;
  eo.seed = options.seed;
  eo.miss_quality = options.miss_quality;
  eo.confidence = options.confidence;
  eo.cancelled = options.cancelled;
  if (spec.dim() == 3) eo.com_resolution = 10;  // 10^3 nodes: the joint Monte Carlo stays ~4000-D
  r.evaluation = grasp::evaluate_grasp(*object.gp, spec, eo);
  r.analytic_seconds = seconds_since(t0);
  if (options.samples > 0) {
    if (before_monte_carlo) before_monte_carlo();
    const auto t1 = std::chrono::steady_clock::now();
    grasp::QualityMonteCarloOptions mo;
    mo.samples = options.samples;
    mo.seed = options.seed;
    mo.miss_quality = options.miss_quality;
    mo.cancelled = options.cancelled;
    r.monte_carlo = grasp::monte_carlo_quality(*object.gp, r.evaluation, spec.friction, mo);
    r.monte_carlo_seconds = seconds_since(t1);
  }
  return r;
}

json fit_report(const FittedObject& object) {
  return {{"solver", object.choice.solver}, {"kernel", object.choice.kernel}, {"reason", object.choice.reason},
          {"hyperparameters", object.hyperparameter_method}, {"observations", object.observations_given},
          {"fitted_observations", object.gp->data().num_observations()}, {"binning", object.binning},
          {"support_cap", object.support_cap}, {"observed_as", object.observed_as}, {"prior_mean", object.prior_mean}};
}

json grasp_report(const FittedObject& object, const grasp::GraspSpec& spec, const GraspJobResult& result,
                  const GraspJobOptions& options) {
  const auto& ev = result.evaluation;
  json j;
  j["object"] = object.name;
  j["fit_seconds"] = object.fit_seconds;
  j["fit"] = fit_report(object);
  j["log_params"] = vec(object.gp->log_params());
  j["param_names"] = object.gp->param_names();
  j["grasp"] = json::parse(grasp::grasp_to_json(spec));
  j["contact_model"] = grasp::contact_model_name(spec.torsion);  // "point" or "soft_finger" (grasp.h)
  j["torsion"] = spec.torsion;
  Eigen::Index most = 0;
  for (const auto& l : ev.lines) most = std::max(most, l.line.size());
  j["points_per_line"] = most;  // the largest T (refined lines differ; each line has "points")
  j["lines"] = json::array();
  for (const auto& l : ev.lines) {
    json lj{{"t", vec(l.line.t)}, {"probability", vec(l.contact.probability)}, {"p_miss", l.contact.p_miss},
            {"missed", l.missed}, {"contact_jitter", l.contact.jitter_added}, {"points", l.line.size()}};
    const auto& rf = l.refinement;
    if (rf.refined) {
      json windows = json::array();
      json kept = json::array();
      for (const auto& [t0, t1] : rf.windows) windows.push_back({t0, t1});
      for (const auto& [t0, t1] : rf.kept_windows) kept.push_back({t0, t1});
      lj["refinement"] = {{"refined", true}, {"scan_points", rf.scan_points}, {"scan_step", rf.scan_step}, {"fine_step", rf.fine_step},
                          {"windows", windows}, {"kept_windows", kept}, {"coarse_step", rf.coarse_step},
                          {"excluded_bound", rf.excluded_bound}};
    } else {
      lj["refinement"] = {{"refined", false}};
    }
    if (!l.missed) {
      lj["expected_contact"] = vec(l.contact_parameters.mean);
      lj["contact_deviation"] = l.contact_parameters.expected_deviation;
      if (!l.normal_undefined) {
        lj["mean_normal"] = vec(l.normal_parameters.mean_direction);
        lj["normal_deviation"] = l.normal_parameters.expected_deviation;
        lj["mean_resultant_length"] = l.normal_parameters.mean_resultant_length;
      }
      lj["normal_points"] = l.normal_points;
      lj["normal_weight_left_out"] = l.normal_weight_left_out;
      lj["normal_model"] = grasp::to_string(l.normal_model);
      lj["normal_fallback"] = l.normal_fallback();
      if (l.normal_pass.ran) lj["normal_pass"] = normal_pass_json(l.normal_pass);
    }
    j["lines"].push_back(lj);
  }
  j["center_of_mass"] = {{"mean", vec(ev.com.mean)}, {"inside_probability", ev.com.inside_probability},
                         {"outside_likely", ev.com.outside_likely}, {"expected_area", ev.com.expected_area},
                         {"expected_deviation", ev.com.expected_deviation}, {"samples", ev.com.sampled_distance.size()},
                         {"jitter", ev.com.jitter_added}};
  j["status"] = ev.status;
  j["p_miss_max"] = ev.p_miss_max;
  j["p_miss_union_bound"] = ev.p_miss_union;
  j["miss_quality"] = options.miss_quality;
  j["expected_quality"] = ev.expected_quality;
  j["lower_quality"] = ev.lower_quality;
  if (ev.expected_valid) {
    j["force_closure"] = ev.lipschitz.expected_quality.force_closure;
    j["lipschitz"] = lipschitz_json(ev.lipschitz);
    j["lipschitz_paper_eq22"] = lipschitz_json(ev.lipschitz_paper);
  }
  if (ev.local.available) {
    const auto& lb = ev.local;
    j["local_bound"] = {{"bound", lb.bound}, {"linearised", lb.linearised}, {"sampled", lb.sampled}, {"lower_bound", lb.lower_bound},
                        {"quality_minus_lower_bound", ev.expected_quality - lb.lower_bound},
                        {"confidence", lb.confidence}, {"t_low", lb.t_low}, {"t_mean", lb.t_mean}, {"t_high", lb.t_high},
                        {"angle_low", lb.angle_low}, {"angle_high", lb.angle_high}, {"com_radius", lb.com_radius},
                        {"gradient", vec(lb.gradient)}, {"local_lower_quality", ev.local_lower_quality},
                        {"tighter_than_b", lb.bound > 0 ? ev.lipschitz.bound / lb.bound : 0.0}};
  } else {
    j["local_bound"] = {{"available", false}, {"reason", ev.local.reason.empty() ? ev.status : ev.local.reason}};
  }
  if (result.monte_carlo) {
    const auto& mc = *result.monte_carlo;
    json m{{"samples", mc.samples}, {"seed", options.seed}, {"mean", mc.mean}, {"variance", mc.variance},
           {"contact_mean", mc.contact_mean}, {"contact_variance", mc.contact_variance},
           {"p_force_closure", mc.p_force_closure}, {"p_miss", mc.p_miss}, {"p_no_object", mc.p_no_object},
           {"p_invalid", mc.p_invalid}, {"histogram_edges", mc.histogram_edges},
           {"histogram_counts", mc.histogram_counts}, {"jitter", mc.jitter_added}, {"joint_size", mc.joint_size},
           {"gradients_conditioned", mc.gradients_conditioned}, {"conditionals_clipped", mc.conditionals_clipped}};
    if (ev.expected_valid) {
      m["fraction_exceeding_b"] = grasp::bound_violation_fraction(mc, ev.expected_quality, ev.lipschitz.bound);
      m["fraction_exceeding_b_paper"] = grasp::bound_violation_fraction(mc, ev.expected_quality, ev.lipschitz_paper.bound);
      if (ev.local.available)
        m["fraction_exceeding_b_loc"] = grasp::bound_violation_fraction(mc, ev.expected_quality, ev.local.bound);
    }
    j["monte_carlo"] = m;
  }
  j["analytic_seconds"] = result.analytic_seconds;
  j["monte_carlo_seconds"] = result.monte_carlo_seconds;
  return j;
}

json without_timings(const json& report) {
  if (report.is_array()) {
    json out = json::array();
    for (const auto& v : report) out.push_back(without_timings(v));
    return out;
  }
  if (!report.is_object()) return report;
  static const std::string suffix = "_seconds";
  json out = json::object();
  for (auto it = report.begin(); it != report.end(); ++it) {
    const std::string& k = it.key();
    if (k.size() >= suffix.size() && k.compare(k.size() - suffix.size(), suffix.size(), suffix) == 0) continue;
    out[k] = without_timings(it.value());
  }
  return out;
}

json normal_pass_json(const grasp::NormalPassReport& pass) {
  return {{"integration", pass.integration}, {"points_per_shift", pass.points_per_shift},
          {"estimated_tv", pass.estimated_tv}, {"tolerance_met", pass.tolerance_met},
          {"filled_bins", pass.filled_bins}, {"filled_mass", pass.filled_mass}};
}

}  // namespace gpis::pipeline
