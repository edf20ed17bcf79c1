// `gpis demo`: the default job on a bundled object. Render a partial, noisy TSDF
// view of it (as the paper's Fig. 2), fit a GPIS with multi-start hyperparameter
// optimisation, predict over the whole workspace and compare with the truth.
#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.h"
#include "solver_flags.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

namespace gpis::app {
namespace {

struct DemoArgs {
  SolverFlags solver;
  std::string object = "marker";
  std::string kernel = "se";
  int resolution = 25;
  double noise = 0.05;
  int restarts = 3;
  std::uint64_t seed = 1;
  bool full_view = false;
  bool json = false;
  std::string out;
};

int run_demo(const DemoArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto& info = inputs::find_object(a.object);
  inputs::TsdfOptions tsdf;
  tsdf.resolution = a.resolution;
  tsdf.noise_std = a.noise;
  tsdf.seed = a.seed;
  tsdf.occlude = !a.full_view;
  if (a.resolution < 4 || a.resolution > (info.dim == 2 ? 400 : 40))
    throw usage_error("--resolution: " + std::to_string(a.resolution) + " is out of range (4.." +
                      std::to_string(info.dim == 2 ? 400 : 40) + " for a " + std::to_string(info.dim) + "-D object)");
  if (!(a.noise > 0)) throw usage_error("--noise must be > 0");
  const auto rendering = inputs::render_tsdf_full(a.object, tsdf);

  gp::GpOptions gp_options;
  gp_options.solver = checked(a.solver);
  gp::GaussianProcess gp(gp::Kernel::Create(a.kernel, info.dim), rendering.data, gp_options);
  // Start the length scales at a few grid cells: the scale of the surface detail.
  Eigen::VectorXd theta = gp.log_params();
  for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(2.0 * rendering.spacing);
  gp.set_log_params(theta);
  gp::OptimizerOptions opt;
  opt.restarts = a.restarts;
  opt.seed = a.seed;
  const auto report = gp::optimize_hyperparameters(gp, opt);

  // Predict at every grid node and compare with the noise-free TSDF.
  const auto& truth = rendering.truth;
  const Eigen::MatrixXd nodes = truth.points();
  const auto pred = gp.predict(nodes);
  const double tau = tsdf.truncation * rendering.spacing;
  double se_seen = 0, se_hidden = 0, var_seen = 0, var_hidden = 0;
  int n_seen = 0, n_hidden = 0, covered = 0, n_surface = 0;
  for (Eigen::Index i = 0; i < nodes.cols(); ++i) {
    const double t = truth.values[i], e = pred.mean[i] - t;
    const bool seen = rendering.observed[static_cast<size_t>(i)];
    (seen ? se_seen : se_hidden) += e * e;
    (seen ? var_seen : var_hidden) += pred.variance[i];
    (seen ? n_seen : n_hidden) += 1;
    if (std::abs(t) < 0.5 * tau) {  // nodes near the surface: is the truth inside the 2-sigma band?
      ++n_surface;
      if (std::abs(e) <= 2 * std::sqrt(pred.variance[i])) ++covered;
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto rms = [](double s, int n) { return n > 0 ? std::sqrt(s / n) : 0.0; };

  nlohmann::json j;
  j["object"] = a.object;
  j["dim"] = info.dim;
  j["observations"] = rendering.data.num_values();
  j["grid_nodes"] = nodes.cols();
  j["kernel"] = a.kernel;
  const Eigen::VectorXd theta_fit = gp.log_params();
  j["log_params"] = std::vector<double>(theta_fit.data(), theta_fit.data() + theta_fit.size());
  j["param_names"] = gp.param_names();
  j["lml"] = gp.log_marginal_likelihood();
  j["starts"] = report.starts.size();
  j["prior_mean"] = gp.prior_mean();
  j["rmse_observed"] = rms(se_seen, n_seen);
  j["rmse_occluded"] = rms(se_hidden, n_hidden);
  j["mean_sigma_observed"] = n_seen ? std::sqrt(var_seen / n_seen) : 0.0;
  j["mean_sigma_occluded"] = n_hidden ? std::sqrt(var_hidden / n_hidden) : 0.0;
  j["surface_nodes"] = n_surface;
  j["surface_within_2sigma"] = n_surface ? static_cast<double>(covered) / n_surface : 0.0;
  j["jitter"] = gp.summary().jitter;
  j["seconds"] = seconds;
  if (!a.out.empty()) gp::write_file_atomically(a.out, j.dump(2) + "\n");
  if (a.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << std::setprecision(4);
  std::cout << "gpis demo: bundled object '" << a.object << "' (" << info.description << ")\n"
            << "  observed " << rendering.data.num_values() << " of " << nodes.cols() << " TSDF nodes"
            << (a.full_view ? "" : " (one view; the far side is occluded)") << ", noise sigma " << a.noise << "\n"
            << "  kernel " << a.kernel << ", " << report.starts.size() << " optimiser starts, LML "
            << gp.log_marginal_likelihood() << "\n  hyperparameters:";
  const auto names = gp.param_names();
  for (int p = 0; p < gp.num_params(); ++p) std::cout << " " << names[static_cast<size_t>(p)].substr(4) << "=" << std::exp(theta_fit[p]);
  std::cout << "\n  prediction at every node vs the true TSDF:\n"
            << "    RMSE observed " << rms(se_seen, n_seen) << ", occluded " << rms(se_hidden, n_hidden) << "\n"
            << "    mean sigma observed " << j["mean_sigma_observed"].get<double>() << ", occluded "
            << j["mean_sigma_occluded"].get<double>() << "\n"
            << "    near-surface nodes with the truth inside the 2-sigma band: " << covered << " / " << n_surface << "\n"
            << "  done in " << seconds << " s\n";
  return 0;
}

CommandRegistration demo_registration{
    "demo", "Fit and predict a GPIS on a bundled object and compare with its true shape (the default job)",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<DemoArgs>();
      sub.add_option("--object", a->object, "bundled object (see `gpis objects`; default marker)")->type_name("NAME");
      sub.add_option("--kernel", a->kernel, "se|matern32|matern52|thinplate|wendland2|wendland4 (default se)");
      sub.add_option("--resolution", a->resolution, "TSDF nodes per axis (default 25, as the paper)")->type_name("N");
      sub.add_option("--noise", a->noise, "TSDF noise sigma in grid cells (default 0.05)")->type_name("S");
      add_solver_flags(sub, a->solver);
      sub.add_option("--restarts", a->restarts, "random optimiser starts besides the initial guess (default 3)");
      sub.add_option("--seed", a->seed, "seed of the noise and the random starts (default 1)")->type_name("S");
      sub.add_flag("--full-view", a->full_view, "observe every node instead of one occluded view");
      sub.add_flag("--json", a->json, "print the summary as JSON");
      sub.add_option("--out", a->out, "also write the JSON summary to FILE (atomically)")->type_name("FILE");
      return [a] { return run_demo(*a); };
    }};

}  // namespace
}  // namespace gpis::app
