// gpis.GaussianProcess, gpis.load_model and gpis.fit_object (libgp, libpipeline's object fit).
#include <algorithm>
#include <chrono>
#include <sstream>

#include "common.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/model_io.h"
#include "gpis/solvers/solver.h"

namespace gpis::python {

namespace {

using Clock = std::chrono::steady_clock;

std::string solver_list() {
  std::string s;
  for (const auto& n : solvers::SolverNames()) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// "auto": the library's own choice. While the registry has no "auto" back end that is
// SolverOptions{}.type; once it has one, "auto" is passed on.
std::string solver_type(const std::string& name) {
  const auto names = solvers::SolverNames();
  if (name == "auto" && std::find(names.begin(), names.end(), "auto") == names.end()) return solvers::SolverOptions{}.type;
  if (std::find(names.begin(), names.end(), name) == names.end())
    throw usage_error("solver: unknown solver '" + name + "' (expected auto or one of " + solver_list() + ")");
  return name;
}

// The settings of SolverOptions by name (solver_options={...}).
void apply_solver_options(solvers::SolverOptions& o, const py::dict& d) {
  for (const auto& kv : d) {
    const std::string k = py::str(kv.first);
    const py::handle v = kv.second;
    auto num = [&] { return v.cast<double>(); };
    auto integer = [&] { return v.cast<int>(); };
    if (k == "jitter_initial") o.jitter_initial = num();
    else if (k == "jitter_max") o.jitter_max = num();
    else if (k == "threads") o.threads = integer();
    else if (k == "tolerance") o.tolerance = num();
    else if (k == "max_iterations") o.max_iterations = integer();
    else if (k == "preconditioner") o.preconditioner = v.cast<std::string>();
    else if (k == "preconditioner_rank") o.preconditioner_rank = integer();
    else if (k == "probe_vectors") o.probe_vectors = integer();
    else if (k == "lanczos_steps") o.lanczos_steps = integer();
    else if (k == "max_matrix_gb") o.max_matrix_gb = num();
    else if (k == "inducing") o.inducing = integer();
    else if (k == "selection") o.selection = v.cast<std::string>();
    else if (k == "variance") o.variance = v.cast<std::string>();
    else if (k == "seed") o.seed = v.cast<std::uint64_t>();
    else if (k == "ordering") o.ordering = v.cast<std::string>();
    else if (k == "update_capacity") o.update_capacity = integer();
    else throw usage_error("solver_options: unknown setting '" + k + "' (see help(gpis.GaussianProcess))");
  }
}

std::string solver_options_doc() {
  const solvers::SolverOptions o{};
  std::ostringstream s;
  s << "jitter_initial=" << o.jitter_initial << ", jitter_max=" << o.jitter_max << ", threads=" << o.threads
    << " (BLAS threads; 0 leaves them), tolerance=" << o.tolerance << ", max_iterations=" << o.max_iterations
    << ", preconditioner='" << o.preconditioner << "', preconditioner_rank=" << o.preconditioner_rank
    << ", probe_vectors=" << o.probe_vectors << ", lanczos_steps=" << o.lanczos_steps
    << ", max_matrix_gb=" << o.max_matrix_gb << " (cg); inducing=" << o.inducing << ", selection='" << o.selection
    << "', variance='" << o.variance << "', seed=" << o.seed << " (sor, sod); ordering='" << o.ordering
    << "', update_capacity=" << o.update_capacity << " (sparse)";
  return s.str();
}

// The workspace of a GP built in Python: the observations' bounding box (as pipeline::fit_object
// does for a CSV), its centre inside.
void default_frame(pipeline::FittedObject& fo) {
  const Eigen::MatrixXd& X = fo.gp->data().X;
  fo.workspace.lower = X.rowwise().minCoeff();
  fo.workspace.upper = X.rowwise().maxCoeff();
  fo.center = 0.5 * (fo.workspace.lower + fo.workspace.upper);
  fo.spacing = (fo.workspace.upper - fo.workspace.lower).maxCoeff() / 24.0;
}

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

py::dict report_dict(const gp::OptimizationReport& r) {
  py::list starts;
  for (const auto& s : r.starts) {
    py::dict d;
    d["initial"] = vector_out(s.initial);
    d["final"] = vector_out(s.final);
    d["lml"] = s.lml;
    d["evaluations"] = s.evaluations;
    d["nlopt_result"] = s.nlopt_result;
    d["status"] = s.status;
    d["ok"] = s.ok;
    starts.append(d);
  }
  py::dict out;
  out["best"] = r.best;
  out["best_lml"] = r.best_lml();
  out["starts"] = starts;
  return out;
}

std::unique_ptr<Model> make_model(const py::object& X, const py::object& y, const py::object& noise,
                                  const std::string& kernel, const py::object& ard, const std::string& solver,
                                  const py::object& solver_options, const py::object& prior_mean, bool learn_noise,
                                  const py::object& normals, double normal_noise, const py::object& log_params,
                                  const py::object& workspace, const std::string& name) {
  gp::TrainingData d;
  d.X = points_in(X, "X");
  d.dim = static_cast<int>(d.X.rows());
  const Eigen::Index n = d.X.cols();
  if (n == 0) throw usage_error("X: no points (expected shape (n, d) with n >= 1)");
  d.y = vector_in(y, "y", n);
  d.noise_var = scalar_or_vector_in(noise, "noise", n);
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(d.noise_var[i] > 0))
      throw input_error("noise: entry " + std::to_string(i) + " is " + std::to_string(d.noise_var[i]) +
                        " (expected a variance > 0)");
  if (!normals.is_none()) {
    // One row per point of X, as the CSV's nx,ny[,nz]; a zero row is "no normal here".
    const Eigen::MatrixXd N = points_in(normals, "normals", d.dim);
    if (N.cols() != n)
      throw usage_error("normals: expected an array of shape (" + std::to_string(n) + ", " + std::to_string(d.dim) +
                        "), one row per point of X, got " + std::to_string(N.cols()) + " rows");
    if (!(normal_noise > 0) || !std::isfinite(normal_noise))
      throw usage_error("normal_noise: " + std::to_string(normal_noise) + " (expected a variance > 0)");
    std::vector<Eigen::Index> keep;
    for (Eigen::Index j = 0; j < n; ++j)
      if (N.col(j).squaredNorm() > 0) keep.push_back(j);
    d.grad_X.resize(d.dim, static_cast<Eigen::Index>(keep.size()));
    d.grad.resize(d.dim, static_cast<Eigen::Index>(keep.size()));
    for (std::size_t k = 0; k < keep.size(); ++k) {
      d.grad_X.col(static_cast<Eigen::Index>(k)) = d.X.col(keep[k]);
      d.grad.col(static_cast<Eigen::Index>(k)) = N.col(keep[k]);
    }
    d.grad_noise_var = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(keep.size()), normal_noise);
  }
  gp::GpOptions o;
  if (prior_mean.is_none()) {
  } else if (py::isinstance<py::str>(prior_mean)) {
    o.mean = gp::PriorMean::Parse(prior_mean.cast<std::string>(), "prior_mean");
  } else {
    const double v = prior_mean.cast<double>();
    if (!std::isfinite(v)) throw usage_error("prior_mean: not finite");
    o.mean.kind = gp::PriorMean::Kind::Constant;
    o.mean.value = v;
  }
  o.learn_noise = learn_noise;
  o.solver.type = solver_type(solver);
  if (!solver_options.is_none()) apply_solver_options(o.solver, solver_options.cast<py::dict>());
  auto k = ard.is_none() ? gp::Kernel::Create(kernel, d.dim) : gp::Kernel::Create(kernel, d.dim, ard.cast<bool>());
  auto m = std::make_unique<Model>();
  m->fo.name = name;
  m->fo.gp = std::make_unique<gp::GaussianProcess>(std::move(k), std::move(d), o);
  if (!log_params.is_none()) m->gp().set_log_params(vector_in(log_params, "log_params", m->gp().num_params()));
  default_frame(m->fo);
  if (!workspace.is_none()) {
    const py::dict w = workspace.cast<py::dict>();
    if (!w.contains("lower") || !w.contains("upper")) throw usage_error("workspace: expected {'lower': (d,), 'upper': (d,)}");
    m->fo.workspace.lower = vector_in(w["lower"], "workspace lower", m->gp().data().dim);
    m->fo.workspace.upper = vector_in(w["upper"], "workspace upper", m->gp().data().dim);
    m->fo.workspace.validate();
    m->fo.center = 0.5 * (m->fo.workspace.lower + m->fo.workspace.upper);
  }
  return m;
}

}  // namespace

void bind_gp(py::module_& m) {
  static const std::string class_doc = std::string(R"doc(
A GPIS: GP regression on signed-distance observations (f = 0 on the surface, f > 0 outside,
f < 0 inside; paper Sec. III, eqs. 2-7), with predictions of f, its gradient and their joint
covariance.

GaussianProcess(X, y, noise, *, kernel='se', ard=None, solver='auto', solver_options=None,
                   prior_mean=None, learn_noise=False, normals=None, normal_noise=0.01,
                   log_params=None, workspace=None, name='python')

X       (n, d) points, d = 1, 2 or 3
y       (n,) observed values of f
noise   the noise VARIANCE of each value: a float, or (n,) (eq. 1 with one sigma_i^2 per point;
        sklearn's `alpha`)
kernel  se | matern32 | matern52 | thinplate | wendland2 | wendland4; ard=None takes the
        library's default (one length scale per dimension where it applies)
solver  'auto' or a back end by name. The library's registry has no 'auto' back end yet, so
        'auto' is its default back end, SolverOptions{}.type (once the registry has one, 'auto'
        is passed on). solver_options: a dict of the back end's settings (see below)
prior_mean  None (the library's default: the largest observed value), 'zero', 'max' or a number
learn_noise  one extra hyperparameter log s scales every noise variance by s^2
normals (n, d) observed gradients of f at the points of X (a zero row: none there), each
        component with variance normal_noise
log_params  initial hyperparameters in log space (order: param_names)
workspace  {'lower': (d,), 'upper': (d,)}: the box of the grasp stages (default: the bounding
        box of X, with its centre as the object's centre)
name    the label of grasp reports ("object")

The model is not fitted until fit() or optimize().
)doc") + "\nBack ends: " + solver_list() + ". solver_options and their defaults (SolverOptions{}): " +
                                        solver_options_doc() + ".\n";
  py::class_<Model, std::unique_ptr<Model>> cls(m, "GaussianProcess", class_doc.c_str());
  const gp::GpOptions gpo{};
  const gp::CsvOptions csv{};
  cls.def(py::init(&make_model), py::arg("X"), py::arg("y"), py::arg("noise"), py::kw_only(), py::arg("kernel") = "se",
          py::arg("ard") = py::none(), py::arg("solver") = "auto", py::arg("solver_options") = py::none(),
          py::arg("prior_mean") = py::none(), py::arg("learn_noise") = gpo.learn_noise, py::arg("normals") = py::none(),
          py::arg("normal_noise") = csv.gradient_noise_std * csv.gradient_noise_std,
          py::arg("log_params") = py::none(), py::arg("workspace") = py::none(), py::arg("name") = "python");

  cls.def_property_readonly("dim", [](Model& s) { return s.gp().data().dim; }, "Dimension d of the points.");
  cls.def_property_readonly("n", [](Model& s) { return s.gp().data().num_values(); }, "Number of value observations.");
  cls.def_property_readonly("num_gradients", [](Model& s) { return s.gp().data().num_gradients(); },
                            "Number of gradient (normal) observations.");
  cls.def_property_readonly("name", [](Model& s) { return s.fo.name; });
  cls.def_property_readonly("kernel", [](Model& s) { return s.gp().kernel().name(); });
  cls.def_property_readonly("binning", [](Model& s) { return s.fo.binning; },
                            "fit_object: whether the observations were merged per cell (bin=), how and why; '' otherwise.");
  cls.def_property_readonly("support_cap", [](Model& s) { return s.fo.support_cap; },
                            "fit_object: a compact kernel's cap on its support and why; '' otherwise.");
  cls.def_property_readonly("solver", [](Model& s) { return s.gp().solver().name(); }, "The back end's name.");
  cls.def_property_readonly("prior_mean", [](Model& s) -> py::object {
    const gp::PriorMean& mean = s.gp().options().mean;
    if (mean.kind != gp::PriorMean::Kind::Ellipsoid) return py::float_(s.gp().prior_mean());
    py::dict out;
    out["kind"] = "ellipsoid";
    out["center"] = vector_out(mean.center);
    out["radii"] = vector_out(mean.radii);
    out["axes"] = matrix_out(mean.axes);
    return out;
  }, "The prior mean: its value when it is a constant ('zero', 'max', a number); for an ellipsoid\n"
     "(fit_object on surface samples) a dict with 'kind', 'center' (d,), 'radii' (d,) and 'axes' (d, d),\n"
     "the principal axes as columns.");
  cls.def_property_readonly("prior_mean_reason", [](Model& s) { return s.fo.prior_mean; },
                            "fit_object: the prior mean used and why (as `gpis grasp`'s fit.prior_mean); '' otherwise.");
  cls.def_property_readonly("fitted", [](Model& s) { return without_gil(&s, [&] { return s.gp().fitted(); }); });
  cls.def_property_readonly("X", [](Model& s) { return points_out(without_gil(&s, [&] { return s.gp().data().X; })); },
                            "The value observations' points (n, d) (a copy).");
  cls.def_property_readonly("y", [](Model& s) { return vector_out(without_gil(&s, [&] { return s.gp().data().y; })); });
  cls.def_property_readonly("noise", [](Model& s) { return vector_out(without_gil(&s, [&] { return s.gp().data().noise_var; })); },
                            "The noise variances (n,).");
  cls.def_property_readonly("param_names", [](Model& s) { return s.gp().param_names(); },
                            "Names of the log hyperparameters, in the order of log_params and of `gpis fit`'s summary.");
  cls.def_property(
      "log_params", [](Model& s) { return vector_out(without_gil(&s, [&] { return s.gp().log_params(); })); },
      [](Model& s, const py::object& v) {
        const Eigen::VectorXd theta = vector_in(v, "log_params", s.gp().num_params());
        without_gil(&s, [&] { s.gp().set_log_params(theta); return 0; });
      },
      "The hyperparameters in log space (order: param_names). Setting them unfits the model.");
  cls.def_property_readonly("bounds", [](Model& s) {
    const auto b = without_gil(&s, [&] { return std::make_pair(s.gp().lower_bounds(), s.gp().upper_bounds()); });
    return py::make_tuple(vector_out(b.first), vector_out(b.second));
  }, "(lower, upper) bounds of log_params.");
  cls.def_property_readonly("workspace", [](Model& s) {
    py::dict d;
    d["lower"] = vector_out(s.fo.workspace.lower);
    d["upper"] = vector_out(s.fo.workspace.upper);
    return d;
  }, "The default workspace box of the grasp stages: {'lower', 'upper'}.");
  cls.def_property_readonly("summary", [](Model& s) {
    return summary_dict(without_gil(&s, [&] { return s.gp().summary(); }));
  }, "The back end's summary of the last fit (termination, message, jitter, seconds, ...).");

  cls.def("fit", [](Model& s) {
    const auto summary = interruptible<solvers::Summary>(&s, [&](const std::function<bool()>& cancelled) {
      const auto t0 = Clock::now();
      auto r = s.gp().fit(cancelled);
      s.fo.fit_seconds = seconds_since(t0);
      return r;
    });
    return summary_dict(summary);
  }, "Factorise at the current hyperparameters (one call of the back end; releases the GIL).\n"
     "Returns the back end's summary; NumericalError when it fails. Ctrl-C raises\n"
     "KeyboardInterrupt at the back end's next stage (dense: every 512-column tile above\n"
     "n = 4096; cg: every iteration; sor: every 8192 rows; sparse: between assembly, ordering and\n"
     "factorisation) and leaves the model unfitted: call fit() again.");

  const gp::OptimizerOptions oo{};
  cls.def("optimize", [](Model& s, int restarts, std::uint64_t seed, int threads, const std::string& local_algorithm,
                         const std::string& global_algorithm, int max_evaluations) {
    gp::OptimizerOptions o;
    o.restarts = restarts;
    o.seed = seed;
    o.threads = threads;
    o.local_algorithm = local_algorithm;
    o.global_algorithm = global_algorithm;
    o.max_evaluations = max_evaluations;
    const auto report = interruptible<gp::OptimizationReport>(&s, [&](const std::function<bool()>& cancelled) {
      o.cancelled = cancelled;
      const auto t0 = Clock::now();
      auto r = gp::optimize_hyperparameters(s.gp(), o);
      s.fo.fit_seconds = seconds_since(t0);
      s.report = r;
      return r;
    });
    return report_dict(report);
  }, "Maximise the log marginal likelihood (Sec. III.B): the current log_params plus `restarts`\n"
     "seeded log-uniform starts, each by NLopt's local_algorithm (after global_algorithm if given),\n"
     "run on `threads` threads (0: every core; the result does not depend on it). Leaves the model\n"
     "at the best start, fitted. Returns {'best', 'best_lml', 'starts': [...]}. Ctrl-C stops it\n"
     "within one LML evaluation (KeyboardInterrupt; the model is as before the call).",
     py::kw_only(), py::arg("restarts") = oo.restarts, py::arg("seed") = oo.seed, py::arg("threads") = oo.threads,
     py::arg("local_algorithm") = oo.local_algorithm, py::arg("global_algorithm") = oo.global_algorithm,
     py::arg("max_evaluations") = oo.max_evaluations);

  cls.def("log_marginal_likelihood", [](Model& s, bool gradient) -> py::object {
    auto e = without_gil(&s, [&] { return s.gp().lml_estimate(gradient); });
    if (!gradient) return py::float_(e.value);
    return py::make_tuple(e.value, vector_out(std::move(e.gradient)));
  }, "log p(y | X, theta) at the fitted hyperparameters; gradient=True returns (lml, d lml /\n"
     "d log_params).", py::arg("gradient") = false);

  cls.def("predict", [](Model& s, const py::object& Q, bool gradient) -> py::object {
    const Eigen::MatrixXd P = points_in(Q, "Q", s.gp().data().dim);
    auto p = without_gil(&s, [&] { return s.gp().predict(P, gradient); });
    if (!gradient) return py::make_tuple(vector_out(std::move(p.mean)), vector_out(std::move(p.variance)));
    // gradient: dim x q is (q, dim); gradient_cov: dim x (dim q), block t = cov(grad f(q_t)) is (q, dim, dim).
    const auto d = static_cast<py::ssize_t>(s.gp().data().dim), q = static_cast<py::ssize_t>(P.cols());
    auto* cov = new Eigen::MatrixXd(std::move(p.gradient_cov));
    const auto b = static_cast<py::ssize_t>(sizeof(double));
    py::array gc = py::array_t<double>({q, d, d}, {b * d * d, b * d, b}, cov->data(),
                                       py::capsule(cov, [](void* c) { delete static_cast<Eigen::MatrixXd*>(c); }));
    return py::make_tuple(vector_out(std::move(p.mean)), vector_out(std::move(p.variance)),
                          points_out(std::move(p.gradient)), gc);
  }, "Posterior at the points Q (q, d) (eqs. 3-4): (mean, variance), and with gradient=True also the\n"
     "mean gradient (q, d) and its covariance (q, d, d).", py::arg("Q"), py::arg("gradient") = false);

  cls.def("joint", [](Model& s, const py::object& Q, bool gradient, const py::object& gradients_from) {
    const Eigen::MatrixXd P = points_in(Q, "Q", s.gp().data().dim);
    if (!gradients_from.is_none()) {
      if (!gradient) throw usage_error("joint: gradients_from needs gradient=True");
      const auto g0 = gradients_from.cast<Eigen::Index>();
      auto j = without_gil(&s, [&] { return s.gp().predict_joint(P, g0); });
      return py::make_tuple(vector_out(std::move(j.mean)), matrix_out(std::move(j.cov)));
    }
    auto j = without_gil(&s, [&] { return s.gp().predict_joint(P, gradient); });
    return py::make_tuple(vector_out(std::move(j.mean)), matrix_out(std::move(j.cov)));
  }, "The joint posterior of f (and grad f) over the points Q (T, d) (eq. 9): (mean, cov). Order:\n"
     "f(q_0..q_{T-1}) first, then grad f(q_t) for t = 0..T-1: index of d_i f(q_t) = T + t*d + i.\n"
     "gradients_from=g: the gradients at q_g..q_{T-1} only (index of d_i f(q_t) = T + (t-g)*d + i), as\n"
     "for a centre-of-mass grid's values (the first g points) with a line's gradients.",
     py::arg("Q"), py::arg("gradient") = true, py::arg("gradients_from") = py::none());

  cls.def("add_observations", [](Model& s, const py::object& X, const py::object& y, const py::object& noise) {
    const Eigen::MatrixXd P = points_in(X, "X", s.gp().data().dim);
    const Eigen::VectorXd v = vector_in(y, "y", P.cols());
    const Eigen::VectorXd nv = scalar_or_vector_in(noise, "noise", P.cols());
    for (Eigen::Index i = 0; i < nv.size(); ++i)
      if (!(nv[i] > 0)) throw input_error("noise: entry " + std::to_string(i) + " is not > 0 (expected a variance > 0)");
    return summary_dict(without_gil(&s, [&] { return s.gp().add_observations(P, v, nv); }));
  }, "New value observations at the current hyperparameters: the back end's incremental update\n"
     "(sparse: a bordered factor) or a refit. Returns the summary.", py::arg("X"), py::arg("y"), py::arg("noise"));

  cls.def("save", [](Model& s, const std::string& path) {
    without_gil(&s, [&] { gp::save_model(path, s.gp(), s.report ? &*s.report : nullptr); return 0; });
  }, "Write the model file (the `gpis fit --out` schema, docs/cli.md) atomically.", py::arg("path"));
  cls.def("to_json", [](Model& s) { return without_gil(&s, [&] { return gp::model_to_json(s.gp(), s.report ? &*s.report : nullptr); }); },
          "The model file's text.");

  cls.def("copy", [](Model& s) {
    auto out = std::make_unique<Model>();
    without_gil(&s, [&] {
      out->fo.name = s.fo.name;
      out->fo.gp = std::make_unique<gp::GaussianProcess>(s.gp());  // refits when s is fitted
      out->fo.workspace = s.fo.workspace;
      out->fo.center = s.fo.center;
      out->fo.spacing = s.fo.spacing;
      out->fo.fit_seconds = s.fo.fit_seconds;
      out->report = s.report;
      return 0;
    });
    return out;
  }, "An independent copy (refitted if this one is fitted).");

  cls.def("__repr__", [](Model& s) {
    return "<gpis.GaussianProcess " + s.fo.name + ": " + std::to_string(s.gp().data().num_values()) + " values, " +
           std::to_string(s.gp().data().dim) + "-D, kernel " + s.gp().kernel().name() + ", solver " +
           s.gp().solver().name() + (s.gp().fitted() ? ", fitted>" : ", not fitted>");
  });

  // Times one fit() in C++ (the benchmark's reference for the binding's overhead).
  cls.def("_fit_seconds_in_cpp", [](Model& s) {
    return without_gil(&s, [&] {
      const auto t0 = Clock::now();
      s.gp().fit();
      return seconds_since(t0);
    });
  });

  // The steady-clock interval (seconds) of one fit() inside C++: the GIL test checks that two
  // threads' fits overlap in time, which they cannot while the GIL is held.
  cls.def("_fit_interval_in_cpp", [](Model& s) {
    return without_gil(&s, [&] {
      const auto t0 = Clock::now();
      s.gp().fit();
      const auto t1 = Clock::now();
      return std::make_pair(std::chrono::duration<double>(t0.time_since_epoch()).count(),
                            std::chrono::duration<double>(t1.time_since_epoch()).count());
    });
  });

  m.def("load_model", [](const std::string& path) {
    auto loaded = without_gil(nullptr, [&] { return gp::load_model_file(path); });
    auto out = std::make_unique<Model>();
    out->fo.name = path;
    out->fo.gp = std::move(loaded.gp);
    out->report = loaded.report;
    default_frame(out->fo);
    if (!loaded.warnings.empty()) {
      auto warn = py::module_::import("warnings").attr("warn");
      for (const auto& w : loaded.warnings) warn(path + ": " + w, py::module_::import("gpis.errors").attr("GpisWarning"));
    }
    return out;
  }, "Read a model file (written by save() or `gpis fit`) and refit it: a GaussianProcess.\n"
     "Warnings (an LML mismatch, jitter) are issued as gpis.GpisWarning.", py::arg("path"));

  const pipeline::FitSettings fs{};
  m.def("fit_object", [](const py::object& object, const py::object& data, std::uint64_t seed, int restarts, int threads,
                         const std::string& solver, const std::string& kernel, int resolution, int views,
                         const std::string& prior_mean, const py::object& bin, long row_budget) {
    pipeline::ObjectSource src;
    if (!object.is_none()) src.bundled = object.cast<std::string>();
    if (!data.is_none()) src.csv = data.cast<std::string>();
    if (!src.bundled.empty() && !src.csv.empty()) throw usage_error("give object or data, not both");
    pipeline::FitSettings settings;
    settings.seed = seed;
    settings.restarts = restarts;
    settings.threads = threads;
    // "auto" is fit_object's own choice (pipeline::choose_fit), as in `gpis grasp`.
    if (solver != "auto") settings.solver.type = solver_type(solver);
    settings.kernel = kernel;
    settings.resolution = resolution;
    settings.views = views;
    settings.prior_mean = prior_mean;
    // bin: "auto", "off" or a cell side > 0, as `--bin`.
    if (py::isinstance<py::str>(bin)) {
      settings.bin = pipeline::FitSettings::parse_bin(bin.cast<std::string>(), "bin");
    } else {
      const double side = bin.cast<double>();
      if (!(std::isfinite(side) && side > 0.0)) throw usage_error("bin: " + std::to_string(side) + " is not a cell side > 0");
      settings.bin = side;
    }
    if (row_budget < 0) throw usage_error("row_budget: " + std::to_string(row_budget) + " is not >= 0");
    settings.row_budget = row_budget;
    auto out = std::make_unique<Model>();
    out->fo = interruptible<pipeline::FittedObject>(nullptr, [&](const std::function<bool()>& cancelled) {
      settings.cancelled = cancelled;
      return pipeline::fit_object(src, settings);
    });
    return out;
  }, "Fit a GPIS to a bundled object's occluded TSDF view (object=NAME) or a training CSV (data=PATH),\n"
     "exactly as `gpis grasp` and `gpis rank` do (solver='auto': dense with the SE kernel up to 2000\n"
     "observations, Wendland on sparse CHOLMOD beyond (C2 in 2-D, C4 in 3-D); kernel='auto' follows the solver; length\n"
     "scales started at 2 grid cells, multi-start LML with `restarts` random starts; the workspace is\n"
     "the object's, or the data's bounding box plus a margin; resolution: TSDF nodes per axis of a\n"
     "bundled object, 0 for its default; views: N simulated depth cameras around a bundled object\n"
     "instead of the TSDF grid, as `--views` (0: the grid; -1, the default: 4 for a 3-D object unless\n"
     "resolution is given, else the grid); prior_mean: 'auto' (an ellipsoid fitted to the surface\n"
     "points when at least 10% of the values are 0), 'max', 'ellipsoid', 'zero' or a number; bin: 'auto',\n"
     "'off' or a cell side, as `--bin`: the observations merged per cell after the hyperparameters are\n"
     "fitted, the model kept; above row_budget values (0: none) merged before the fit instead, in the smallest\n"
     "cells that leave at most that many; `binning` says what was done). Ctrl-C stops the hyperparameter search with\n"
     "KeyboardInterrupt. Returns a fitted GaussianProcess.",
     py::arg("object") = py::none(), py::kw_only(), py::arg("data") = py::none(), py::arg("seed") = fs.seed,
     py::arg("restarts") = fs.restarts, py::arg("threads") = fs.threads, py::arg("solver") = fs.solver.type,
     py::arg("kernel") = fs.kernel, py::arg("resolution") = fs.resolution, py::arg("views") = fs.views,
     py::arg("prior_mean") = fs.prior_mean, py::arg("bin") = "auto", py::arg("row_budget") = fs.row_budget);

  m.attr("SOLVERS") = solvers::SolverNames();
  m.attr("KERNELS") = gp::Kernel::Names();
  m.attr("DEFAULT_SOLVER") = solvers::SolverOptions{}.type;
}

}  // namespace gpis::python
