// `gpis predict`: posterior mean and variance of f at query points (paper eqs.
// 3-4), and with --gradient the mean gradient and gradient covariance (the
// derivative identities under eq. 4). Output schema: docs/cli.md.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/model_io.h"

namespace {

using namespace gpis;
using namespace gpis::gp;

struct PredictArgs {
  std::string model, query, out, format;
  bool gradient = false;
};

// Text that reads back as the same double (17 significant digits).
std::string number_text(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

const char* kAxis = "xyz";

void write_csv(std::ostream& out, const Points& Q, const Prediction& p, bool gradient) {
  const int dim = static_cast<int>(Q.rows());
  for (int i = 0; i < dim; ++i) out << (i ? "," : "") << kAxis[i];
  out << ",mean,variance";
  if (gradient) {
    for (int i = 0; i < dim; ++i) out << ",g" << kAxis[i];
    for (int i = 0; i < dim; ++i)
      for (int j = i; j < dim; ++j) out << ",cov_" << kAxis[i] << kAxis[j];
  }
  out << "\n";
  for (Eigen::Index t = 0; t < Q.cols(); ++t) {
    for (int i = 0; i < dim; ++i) out << (i ? "," : "") << number_text(Q(i, t));
    out << "," << number_text(p.mean(t)) << "," << number_text(p.variance(t));
    if (gradient) {
      for (int i = 0; i < dim; ++i) out << "," << number_text(p.gradient(i, t));
      for (int i = 0; i < dim; ++i)
        for (int j = i; j < dim; ++j) out << "," << number_text(p.gradient_cov(i, t * dim + j));
    }
    out << "\n";
  }
}

void write_json(std::ostream& out, const std::string& model, const Points& Q, const Prediction& p, bool gradient) {
  using json = nlohmann::ordered_json;  // keys in schema order
  const int dim = static_cast<int>(Q.rows());
  json j;
  j["format"] = "gpis-prediction";
  j["version"] = 1;
  j["model"] = model;
  j["dim"] = dim;
  j["count"] = Q.cols();
  j["clamped_variances"] = p.clamped_variances;
  json points = json::array(), mean = json::array(), variance = json::array();
  json grad = json::array(), grad_cov = json::array();
  for (Eigen::Index t = 0; t < Q.cols(); ++t) {
    json point = json::array();
    for (int i = 0; i < dim; ++i) point.push_back(Q(i, t));
    points.push_back(point);
    mean.push_back(p.mean(t));
    variance.push_back(p.variance(t));
    if (gradient) {
      json g = json::array(), c = json::array();
      for (int i = 0; i < dim; ++i) {
        g.push_back(p.gradient(i, t));
        json row = json::array();
        for (int k = 0; k < dim; ++k) row.push_back(p.gradient_cov(i, t * dim + k));
        c.push_back(row);
      }
      grad.push_back(g);
      grad_cov.push_back(c);
    }
  }
  j["points"] = points;
  j["mean"] = mean;
  j["variance"] = variance;
  if (gradient) {
    j["gradient"] = grad;
    j["gradient_cov"] = grad_cov;
  }
  // One top-level key per line, each value on one line.
  out << "{\n";
  for (auto it = j.begin(); it != j.end(); ++it) {
    out << (it == j.begin() ? "" : ",\n") << " " << json(it.key()).dump() << ": " << it.value().dump();
  }
  out << "\n}\n";
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

int run_predict(const PredictArgs& a) {
  if (a.model.empty()) throw usage_error("--model is required (expected --model MODEL, written by gpis fit)");
  if (a.query.empty()) throw usage_error("--query is required (expected --query FILE, a CSV with columns x,y[,z])");
  if (a.out.empty()) throw usage_error("--out is required (expected --out FILE, the predictions to write)");
  std::string format = a.format;
  if (format.empty()) format = ends_with(a.out, ".json") ? "json" : "csv";
  if (format != "json" && format != "csv") {
    throw usage_error("--format: unknown format '" + a.format + "' (expected json or csv)");
  }

  std::vector<std::string> warnings;
  GaussianProcess gp = load_model(a.model, &warnings);
  for (const auto& w : warnings) std::cerr << "gpis: warning: " << w << "\n";
  const Points Q = read_points_csv(a.query, gp.data().dim);
  const Prediction p = gp.predict(Q, a.gradient);
  // Library results are never NaN unflagged; check before anything is written.
  const bool finite = p.mean.allFinite() && p.variance.allFinite() &&
                      (!a.gradient || (p.gradient.allFinite() && p.gradient_cov.allFinite()));
  if (!finite) throw numerical_error(located(a.model, 0, "the prediction is not finite (expected a well-conditioned model)"));

  AtomicFile file(a.out);
  if (format == "csv") {
    write_csv(file.stream(), Q, p, a.gradient);
  } else {
    write_json(file.stream(), a.model, Q, p, a.gradient);
  }
  file.commit();

  if (p.clamped_variances > 0) {
    std::cerr << "gpis: warning: " << p.clamped_variances
              << " posterior variances were below 0 by round-off and were set to 0\n";
  }
  std::cout << "gpis predict: " << Q.cols() << " points" << (a.gradient ? " with gradients" : "") << ", wrote "
            << a.out << " (" << format << ")\n";
  return 0;
}

const gpis::app::CommandRegistration predict_registration{
    "predict", "Predict the posterior mean and variance (and gradient) of a fitted GPIS at query points",
    [](CLI::App& sub) -> gpis::app::Action {
      auto a = std::make_shared<PredictArgs>();
      sub.footer("Output columns (CSV): x,y[,z],mean,variance[,gx,gy[,gz],cov_xx,cov_xy,...]; schema: docs/cli.md.");
      sub.add_option("--model", a->model, "model file written by gpis fit (required)")->type_name("MODEL");
      sub.add_option("--query", a->query, "CSV of query points with columns x,y[,z] (required; other columns ignored)")
          ->type_name("FILE");
      sub.add_option("--out", a->out, "predictions to write (required; written atomically)")->type_name("FILE");
      sub.add_option("--format", a->format, "json or csv (default: json if --out ends in .json, else csv)")
          ->type_name("json|csv");
      sub.add_flag("--gradient", a->gradient, "also predict the mean gradient and the gradient covariance");
      return [a]() { return run_predict(*a); };
    }};

}  // namespace
