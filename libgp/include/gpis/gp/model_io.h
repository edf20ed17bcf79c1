#pragma once
// Fitted models as JSON files (schema: docs/cli.md, "Model file").
//
// A model file records everything needed to rebuild the GP exactly: the kernel
// (name, ARD, log hyperparameters, bounds), the prior mean, the noise model,
// the back end, and the training data itself. The factorisation is not stored:
// loading re-fits, and checks the recomputed log marginal likelihood against
// the stored one.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"

namespace gpis::gp {

inline constexpr const char* kModelFormat = "gpis-model";
inline constexpr int kModelVersion = 1;

// Serialises a fitted GP (and the optimiser's report, if any) as JSON text.
// Throws gpis::Error (Usage) if gp is not fitted.
std::string model_to_json(const GaussianProcess& gp, const OptimizationReport* report = nullptr);
// The optimiser's report as JSON text, the model file's "optimizer" value: {"best", "starts":
// [{"initial", "final", "lml" (null when not finite), "evaluations", "nlopt_result", "status",
// "ok"}, ...]}, or null without a report.
std::string optimizer_report_json(const OptimizationReport* report);
// model_to_json written atomically to path (gpis::Error Io on failure).
void save_model(const std::string& path, const GaussianProcess& gp, const OptimizationReport* report = nullptr);

struct LoadedModel {
  std::unique_ptr<GaussianProcess> gp;  // re-fitted
  double stored_lml = 0.0;            // as written in the file
  double lml = 0.0;                   // recomputed
  std::optional<OptimizationReport> report;
  std::vector<std::string> warnings;  // e.g. an LML mismatch, jitter added on re-fit
};

// Reads and re-fits a model. Every malformed file is a gpis::Error (Input)
// naming the file and the JSON key; a failing re-fit is a Numerical error.
// `source` names the text in messages.
LoadedModel model_from_json(const std::string& text, const std::string& source);
LoadedModel load_model_file(const std::string& path);

// The GP alone. Warnings (LML mismatch > 1e-6 relative, jitter) go to
// `warnings` when given, else to stderr as "gpis: warning: ...".
GaussianProcess load_model(const std::string& path, std::vector<std::string>* warnings = nullptr);

}  // namespace gpis::gp
