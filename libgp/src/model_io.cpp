// Model files: a fitted GP as JSON, and back (schema: docs/cli.md).
#include "gpis/gp/model_io.h"

#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/gp/read_file.h"

namespace gpis::gp {
namespace {

using json = nlohmann::json;
using ordered_json = nlohmann::ordered_json;  // writing: keys stay in schema order

// Two levels of indentation, every deeper value on one line: a model file stays
// short and readable however many points it holds.
std::string layout(const ordered_json& model) {
  std::string out = "{\n";
  bool first = true;
  for (auto it = model.begin(); it != model.end(); ++it) {
    out += first ? "" : ",\n";
    first = false;
    out += " " + ordered_json(it.key()).dump() + ": ";
    if (it.value().is_object() && !it.value().empty()) {
      out += "{\n";
      bool inner_first = true;
      for (auto jt = it.value().begin(); jt != it.value().end(); ++jt) {
        out += inner_first ? "" : ",\n";
        inner_first = false;
        out += "  " + ordered_json(jt.key()).dump() + ": " + jt.value().dump();
      }
      out += "\n }";
    } else {
      out += it.value().dump();
    }
  }
  return out + "\n}\n";
}

// ---- writing

ordered_json vector_json(const Eigen::VectorXd& v) {
  ordered_json out = ordered_json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(v(i));
  return out;
}

// Columns of a dim x n matrix as n arrays of dim numbers (one per point).
ordered_json columns_json(const Eigen::MatrixXd& M) {
  ordered_json out = ordered_json::array();
  for (Eigen::Index j = 0; j < M.cols(); ++j) out.push_back(vector_json(M.col(j)));
  return out;
}

// JSON has no infinity: a failed start's LML (-inf) is written as null.
ordered_json finite_or_null(double v) { return std::isfinite(v) ? ordered_json(v) : ordered_json(nullptr); }

ordered_json optimizer_json(const OptimizationReport* report) {
  if (!report) return nullptr;
  ordered_json starts = ordered_json::array();
  for (const StartReport& s : report->starts) {
    starts.push_back({{"initial", vector_json(s.initial)},
                      {"final", vector_json(s.final)},
                      {"lml", finite_or_null(s.lml)},
                      {"evaluations", s.evaluations},
                      {"nlopt_result", s.nlopt_result},
                      {"status", s.status},
                      {"ok", s.ok}});
  }
  return {{"best", report->best}, {"starts", starts}};
}

const char* mean_kind_name(PriorMean::Kind kind) {
  switch (kind) {
    case PriorMean::Kind::Zero: return "zero";
    case PriorMean::Kind::Constant: return "constant";
    case PriorMean::Kind::MaxObserved: return "max_observed";
    case PriorMean::Kind::Ellipsoid: return "ellipsoid";
  }
  return "zero";
}

// ---- reading: every access names the key it reads, so a malformed file
// gives "source: key 'a.b[3]': what is wrong (what was expected)".

class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw input_error(located(source_, 0, "key '" + key + "': " + what));
  }

  const json& member(const json& object, const std::string& parent, const std::string& name) const {
    const std::string key = parent.empty() ? name : parent + "." + name;
    if (!object.is_object()) fail(parent.empty() ? "(top level)" : parent, "is not an object (expected a JSON object)");
    const auto it = object.find(name);
    if (it == object.end()) fail(key, "missing (expected it in a gpis model file)");
    return *it;
  }
  double number(const json& object, const std::string& parent, const std::string& name) const {
    return number_value(member(object, parent, name), join(parent, name));
  }
  double number_value(const json& v, const std::string& key) const {
    if (!v.is_number()) fail(key, "is " + std::string(v.type_name()) + " (expected a number)");
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(key, "is not finite (expected a finite number)");
    return d;
  }
  long integer(const json& object, const std::string& parent, const std::string& name) const {
    const json& v = member(object, parent, name);
    if (!v.is_number_integer()) fail(join(parent, name), "is " + std::string(v.type_name()) + " (expected an integer)");
    return v.get<long>();
  }
  bool boolean(const json& object, const std::string& parent, const std::string& name) const {
    const json& v = member(object, parent, name);
    if (!v.is_boolean()) fail(join(parent, name), "is " + std::string(v.type_name()) + " (expected true or false)");
    return v.get<bool>();
  }
  std::string text(const json& object, const std::string& parent, const std::string& name) const {
    const json& v = member(object, parent, name);
    if (!v.is_string()) fail(join(parent, name), "is " + std::string(v.type_name()) + " (expected a string)");
    return v.get<std::string>();
  }
  // An array of numbers; size < 0 means any size.
  Eigen::VectorXd vector(const json& object, const std::string& parent, const std::string& name, long size) const {
    return vector_value(member(object, parent, name), join(parent, name), size);
  }
  Eigen::VectorXd vector_value(const json& v, const std::string& key, long size) const {
    if (!v.is_array()) fail(key, "is " + std::string(v.type_name()) + " (expected an array of numbers)");
    if (size >= 0 && static_cast<long>(v.size()) != size) {
      fail(key, "has " + std::to_string(v.size()) + " entries (expected " + std::to_string(size) + ")");
    }
    Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
    for (std::size_t i = 0; i < v.size(); ++i) {
      out(static_cast<Eigen::Index>(i)) = number_value(v[i], key + "[" + std::to_string(i) + "]");
    }
    return out;
  }
  // n arrays of `rows` numbers -> rows x n matrix (points as columns).
  Eigen::MatrixXd columns(const json& object, const std::string& parent, const std::string& name, int rows,
                          long count) const {
    const std::string key = join(parent, name);
    const json& v = member(object, parent, name);
    if (!v.is_array()) fail(key, "is " + std::string(v.type_name()) + " (expected an array of points)");
    if (count >= 0 && static_cast<long>(v.size()) != count) {
      fail(key, "has " + std::to_string(v.size()) + " points (expected " + std::to_string(count) + ")");
    }
    Eigen::MatrixXd out(rows, static_cast<Eigen::Index>(v.size()));
    for (std::size_t j = 0; j < v.size(); ++j) {
      out.col(static_cast<Eigen::Index>(j)) = vector_value(v[j], key + "[" + std::to_string(j) + "]", rows);
    }
    return out;
  }
  static std::string join(const std::string& parent, const std::string& name) {
    return parent.empty() ? name : parent + "." + name;
  }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

// Runs f; a gpis::Error it throws becomes an Input error naming the key.
template <class F>
auto at_key(const Reader& reader, const std::string& key, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error& e) {
    reader.fail(key, e.what());
  }
}

struct ParsedModel {
  std::unique_ptr<Kernel> kernel;
  TrainingData data;
  GpOptions options;
  int num_params = 0;  // kernel's, plus the noise scale when learned
  double log_scale = 0.0;
  double stored_lml = 0.0;
  std::optional<OptimizationReport> report;
};

OptimizationReport read_report(const Reader& r, const json& opt, int num_params) {
  OptimizationReport report;
  report.best = static_cast<int>(r.integer(opt, "optimizer", "best"));
  const json& starts = r.member(opt, "optimizer", "starts");
  if (!starts.is_array()) r.fail("optimizer.starts", "is not an array (expected an array of starts)");
  for (std::size_t i = 0; i < starts.size(); ++i) {
    const std::string key = "optimizer.starts[" + std::to_string(i) + "]";
    const json& s = starts[i];
    StartReport start;
    start.initial = r.vector(s, key, "initial", num_params);
    start.final = r.vector(s, key, "final", num_params);
    const json& lml = r.member(s, key, "lml");
    start.lml = lml.is_null() ? -std::numeric_limits<double>::infinity() : r.number_value(lml, key + ".lml");
    start.evaluations = static_cast<int>(r.integer(s, key, "evaluations"));
    start.nlopt_result = static_cast<int>(r.integer(s, key, "nlopt_result"));
    start.status = r.text(s, key, "status");
    start.ok = r.boolean(s, key, "ok");
    report.starts.push_back(std::move(start));
  }
  if (report.best < -1 || report.best >= static_cast<int>(report.starts.size())) {
    r.fail("optimizer.best", "is " + std::to_string(report.best) + " (expected -1 or an index into optimizer.starts)");
  }
  return report;
}

}  // namespace

std::string model_to_json(const GaussianProcess& gp, const OptimizationReport* report) {
  if (!gp.fitted()) throw usage_error("model_to_json: the GP is not fitted (expected fit() first)");
  const Kernel& kernel = gp.kernel();
  const GpOptions& options = gp.options();
  const TrainingData& data = gp.data();
  const solvers::Summary& summary = gp.summary();

  ordered_json model;
  model["format"] = kModelFormat;
  model["version"] = kModelVersion;
  model["dim"] = data.dim;
  model["kernel"] = {
      {"name", kernel.name()},
      {"ard", kernel.ard()},
      {"param_names", kernel.param_names()},
      {"log_params", vector_json(kernel.log_params())},
      {"lower_bounds", vector_json(kernel.lower_bounds())},
      {"upper_bounds", vector_json(kernel.upper_bounds())},
  };
  model["prior_mean"] = {{"kind", mean_kind_name(options.mean.kind)}, {"value", gp.prior_mean()}};
  if (options.mean.kind == PriorMean::Kind::Ellipsoid) {
    const Eigen::MatrixXd& R = options.mean.axes;  // columns: the principal axes
    model["prior_mean"]["center"] = vector_json(options.mean.center);
    model["prior_mean"]["radii"] = vector_json(options.mean.radii);
    model["prior_mean"]["axes"] = vector_json(Eigen::Map<const Eigen::VectorXd>(R.data(), R.size()));  // column-major
  }
  model["noise"] = {
      {"learn", options.learn_noise},
      {"scale", gp.noise_scale()},
      {"log_scale", std::log(gp.noise_scale())},
      {"log_scale_lower", options.noise_scale_lower},
      {"log_scale_upper", options.noise_scale_upper},
  };
  const solvers::SolverOptions& so = options.solver;
  model["solver"] = {
      {"type", so.type},
      {"jitter_initial", so.jitter_initial},
      {"jitter_max", so.jitter_max},
      {"threads", so.threads},
      {"tolerance", so.tolerance},
      {"max_iterations", so.max_iterations},
      {"preconditioner", so.preconditioner},
      {"preconditioner_rank", so.preconditioner_rank},
      {"probe_vectors", so.probe_vectors},
      {"lanczos_steps", so.lanczos_steps},
      {"inducing", so.inducing},
      {"selection", so.selection},
      {"variance", so.variance},
      {"ordering", so.ordering},
      {"seed", so.seed},
  };
  model["fit"] = {
      {"lml", gp.log_marginal_likelihood()},
      {"termination", solvers::to_string(summary.termination)},
      {"message", summary.message},
      {"jitter", summary.jitter},
      {"jitter_attempts", summary.jitter_attempts},
      {"seconds", summary.seconds},
  };
  model["data"] = {
      {"n", data.num_values()},
      {"X", columns_json(data.X)},
      {"y", vector_json(data.y)},
      {"noise_var", vector_json(data.noise_var)},
      {"m", data.num_gradients()},
      {"grad_X", columns_json(data.grad_X)},
      {"grad", columns_json(data.grad)},
      {"grad_noise_var", vector_json(data.grad_noise_var)},
  };
  model["optimizer"] = optimizer_json(report);
  // nlohmann writes doubles with enough digits to round-trip exactly.
  return layout(model);
}

std::string optimizer_report_json(const OptimizationReport* report) { return optimizer_json(report).dump(); }

void save_model(const std::string& path, const GaussianProcess& gp, const OptimizationReport* report) {
  write_file_atomically(path, model_to_json(gp, report));
}

namespace {

ParsedModel parse_model(const std::string& text, const std::string& source) {
  ParsedModel parsed;
  const Reader r(source);
  json model;
  try {
    model = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number like 1e4386
    throw input_error(located(source, 0, std::string("not valid JSON: ") + e.what() + " (expected a gpis model file)"));
  }
  if (!model.is_object()) r.fail("(top level)", "is not an object (expected a gpis model file)");
  const std::string format = r.text(model, "", "format");
  if (format != kModelFormat) r.fail("format", "is '" + format + "' (expected '" + kModelFormat + "')");
  const long version = r.integer(model, "", "version");
  if (version != kModelVersion) {
    r.fail("version", "is " + std::to_string(version) + " (expected " + std::to_string(kModelVersion) + ")");
  }
  const long dim = r.integer(model, "", "dim");
  if (dim != 2 && dim != 3) r.fail("dim", "is " + std::to_string(dim) + " (expected 2 or 3)");
  const int d = static_cast<int>(dim);

  // ---- kernel
  const json& k = r.member(model, "", "kernel");
  const std::string kernel_name = r.text(k, "kernel", "name");
  const bool ard = r.boolean(k, "kernel", "ard");
  std::unique_ptr<Kernel> kernel = at_key(r, "kernel.name", [&] { return Kernel::Create(kernel_name, d, ard); });
  const long p = kernel->num_params();
  const Eigen::VectorXd log_params = r.vector(k, "kernel", "log_params", p);
  const Eigen::VectorXd lower = r.vector(k, "kernel", "lower_bounds", p);
  const Eigen::VectorXd upper = r.vector(k, "kernel", "upper_bounds", p);
  at_key(r, "kernel.lower_bounds", [&] { kernel->set_bounds(lower, upper); });
  at_key(r, "kernel.log_params", [&] { kernel->set_log_params(log_params); });

  // ---- options
  GpOptions options;
  const json& mean = r.member(model, "", "prior_mean");
  const std::string kind = r.text(mean, "prior_mean", "kind");
  const double mean_value = r.number(mean, "prior_mean", "value");
  if (kind == "zero") {
    options.mean.kind = PriorMean::Kind::Zero;
  } else if (kind == "constant") {
    options.mean.kind = PriorMean::Kind::Constant;
  } else if (kind == "max_observed") {
    options.mean.kind = PriorMean::Kind::MaxObserved;
  } else if (kind == "ellipsoid") {
    options.mean.kind = PriorMean::Kind::Ellipsoid;
    options.mean.center = r.vector(mean, "prior_mean", "center", dim);
    options.mean.radii = r.vector(mean, "prior_mean", "radii", dim);
    const Eigen::VectorXd axes = r.vector(mean, "prior_mean", "axes", static_cast<long>(dim) * dim);
    options.mean.axes = Eigen::Map<const Eigen::MatrixXd>(axes.data(), dim, dim);
    at_key(r, "prior_mean.radii", [&] { options.mean.validate(d); });
  } else {
    r.fail("prior_mean.kind", "is '" + kind + "' (expected zero, constant, max_observed or ellipsoid)");
  }
  options.mean.value = mean_value;
  const json& noise = r.member(model, "", "noise");
  options.learn_noise = r.boolean(noise, "noise", "learn");
  const double log_scale = r.number(noise, "noise", "log_scale");
  options.noise_scale_lower = r.number(noise, "noise", "log_scale_lower");
  options.noise_scale_upper = r.number(noise, "noise", "log_scale_upper");
  if (!options.learn_noise && log_scale != 0.0) {
    r.fail("noise.log_scale", "is not 0 although noise.learn is false (expected 0: the noise is fixed)");
  }
  const json& s = r.member(model, "", "solver");
  options.solver.type = r.text(s, "solver", "type");
  options.solver.jitter_initial = r.number(s, "solver", "jitter_initial");
  options.solver.jitter_max = r.number(s, "solver", "jitter_max");
  options.solver.threads = static_cast<int>(r.integer(s, "solver", "threads"));
  options.solver.tolerance = r.number(s, "solver", "tolerance");
  options.solver.max_iterations = static_cast<int>(r.integer(s, "solver", "max_iterations"));
  // The back ends' own settings (absent from files written before they were saved: defaults).
  auto& so = options.solver;
  if (s.contains("preconditioner")) so.preconditioner = r.text(s, "solver", "preconditioner");
  if (s.contains("preconditioner_rank")) so.preconditioner_rank = static_cast<int>(r.integer(s, "solver", "preconditioner_rank"));
  if (s.contains("probe_vectors")) so.probe_vectors = static_cast<int>(r.integer(s, "solver", "probe_vectors"));
  if (s.contains("lanczos_steps")) so.lanczos_steps = static_cast<int>(r.integer(s, "solver", "lanczos_steps"));
  if (s.contains("inducing")) so.inducing = static_cast<int>(r.integer(s, "solver", "inducing"));
  if (s.contains("selection")) so.selection = r.text(s, "solver", "selection");
  if (s.contains("variance")) so.variance = r.text(s, "solver", "variance");
  if (s.contains("ordering")) so.ordering = r.text(s, "solver", "ordering");
  if (s.contains("seed")) so.seed = static_cast<std::uint64_t>(r.integer(s, "solver", "seed"));
  at_key(r, "solver.type", [&] { return solvers::Solver::Create(options.solver); });

  // ---- data
  const json& dj = r.member(model, "", "data");
  TrainingData data;
  data.dim = d;
  const long n = r.integer(dj, "data", "n");
  const long m = r.integer(dj, "data", "m");
  if (n < 0) r.fail("data.n", "is negative (expected a count)");
  if (m < 0) r.fail("data.m", "is negative (expected a count)");
  data.X = r.columns(dj, "data", "X", d, n);
  data.y = r.vector(dj, "data", "y", n);
  data.noise_var = r.vector(dj, "data", "noise_var", n);
  data.grad_X = r.columns(dj, "data", "grad_X", d, m);
  data.grad = r.columns(dj, "data", "grad", d, m);
  data.grad_noise_var = r.vector(dj, "data", "grad_noise_var", m);
  at_key(r, "data", [&] { data.validate(source); });

  const json& fit = r.member(model, "", "fit");
  const double stored_lml = r.number(fit, "fit", "lml");

  std::optional<OptimizationReport> report;
  const json& opt = r.member(model, "", "optimizer");
  const int num_params = static_cast<int>(p) + (options.learn_noise ? 1 : 0);
  if (!opt.is_null()) report = read_report(r, opt, num_params);

  parsed.kernel = std::move(kernel);
  parsed.data = std::move(data);
  parsed.options = options;
  parsed.num_params = num_params;
  parsed.log_scale = log_scale;
  parsed.stored_lml = stored_lml;
  parsed.report = std::move(report);
  return parsed;
}

// Sets the stored noise scale, re-fits, and compares the LML with the stored one.
double refit(GaussianProcess& gp, const ParsedModel& parsed, const std::string& source,
             std::vector<std::string>& warnings) {
  const Reader r(source);
  if (parsed.options.learn_noise) {
    Eigen::VectorXd theta = gp.log_params();
    if (theta.size() != parsed.num_params) {
      r.fail("noise.learn", "the GP has " + std::to_string(theta.size()) + " hyperparameters (expected " +
                                std::to_string(parsed.num_params) + ")");
    }
    theta(parsed.num_params - 1) = parsed.log_scale;
    at_key(r, "noise.log_scale", [&] { gp.set_log_params(theta); });
  }
  try {
    const solvers::Summary& summary = gp.fit();
    if (!summary.ok()) {
      warnings.push_back(located(source, 0, std::string("re-fit ended with ") + solvers::to_string(summary.termination) +
                                                ": " + summary.message));
    }
    if (summary.jitter > 0.0) {
      std::ostringstream w;
      w << "re-fit added jitter " << summary.jitter << " to the diagonal after " << summary.jitter_attempts
        << " attempts";
      warnings.push_back(located(source, 0, w.str()));
    }
  } catch (const Error& e) {
    throw Error(e.category(), located(source, 0, std::string("re-fitting the stored model failed: ") + e.what()));
  }
  const double lml = gp.log_marginal_likelihood();
  const double mismatch = std::abs(lml - parsed.stored_lml) / std::max(1.0, std::abs(lml));
  if (!(mismatch <= 1e-6)) {
    std::ostringstream w;
    w.precision(17);
    w << "stored LML " << parsed.stored_lml << " differs from the recomputed " << lml << " (relative " << mismatch
      << " > 1e-6): the file was edited or the library changed";
    warnings.push_back(located(source, 0, w.str()));
  }
  return lml;
}

std::string read_text_file(const std::string& path) { return read_file(path, "model file"); }

}  // namespace

LoadedModel model_from_json(const std::string& text, const std::string& source) {
  ParsedModel parsed = parse_model(text, source);
  const Reader r(source);
  LoadedModel loaded;
  loaded.gp = at_key(r, "data", [&] {
    return std::make_unique<GaussianProcess>(parsed.kernel->clone(), parsed.data, parsed.options);
  });
  loaded.lml = refit(*loaded.gp, parsed, source, loaded.warnings);
  loaded.stored_lml = parsed.stored_lml;
  loaded.report = std::move(parsed.report);
  return loaded;
}

LoadedModel load_model_file(const std::string& path) { return model_from_json(read_text_file(path), path); }

GaussianProcess load_model(const std::string& path, std::vector<std::string>* warnings) {
  ParsedModel parsed = parse_model(read_text_file(path), path);
  std::vector<std::string> found;
  GaussianProcess gp(parsed.kernel->clone(), parsed.data, parsed.options);
  refit(gp, parsed, path, found);
  for (const auto& w : found) {
    if (warnings) {
      warnings->push_back(w);
    } else {
      std::cerr << "gpis: warning: " << w << "\n";
    }
  }
  return gp;
}

}  // namespace gpis::gp
