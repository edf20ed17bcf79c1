#pragma once
// Stage 2 of the job: one grasp on a fitted object — the analytic evaluation (distributions,
// z̄, Q(ḡ), b, b_loc, Q_l; libgrasp's evaluate_grasp) and the Monte Carlo quality over joint
// posterior shapes — and its JSON report. `gpis grasp` prints this report and `gpis batch`
// writes one per (object, grasp), so both carry the same fields.
//
// Report fields whose name ends in "_seconds" are timings; every other field is a pure
// function of the inputs and the seed.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/quality_monte_carlo.h"
#include "gpis/pipeline/object_fit.h"

namespace gpis::pipeline {

struct GraspJobOptions {
  long samples = 1000;         // Monte Carlo shapes (0: none)
  std::uint64_t seed = 1;
  double miss_quality = -1.0;  // the quality of a shape a line misses
  double confidence = 0.99;    // of the local bound b_loc
  // Threads of the evaluation (the lines, OpenMP's kernel assembly, BLAS) and the Monte Carlo,
  // restored after the job; 0: one per core. The evaluation does not depend on it; the Monte
  // Carlo's joint takes OpenBLAS's round-off, which depends on its thread count (the marker's
  // E[Q] moved by 1e-10 between 1 and 2; its counts, such as P(force closure), did not). BLAS on
  // one thread throughout would remove that at 0.4-1 s of `gpis grasp --object box`'s 6.5 s.
  int threads = 0;
  // Polled through the evaluation and between Monte Carlo chunks: true stops the job with
  // gpis::Cancelled. Empty: never cancelled.
  std::function<bool()> cancelled{};
  void validate() const;       // Usage errors naming the flag
};

struct GraspJobResult {
  grasp::GraspEvaluation evaluation;
  std::optional<grasp::QualityMonteCarlo> monte_carlo;
  double analytic_seconds = 0.0, monte_carlo_seconds = 0.0;
};

// Throws Input ("source: workspace: ...") when the grasp's dimension is not the object's.
// `before_monte_carlo` (may be empty) is called between the two parts, for progress notes.
GraspJobResult run_grasp_job(const FittedObject& object, const grasp::GraspSpec& spec, const GraspJobOptions& options,
                             const std::string& source = "grasp", const std::function<void()>& before_monte_carlo = {});

// What the fit used and why (solver, kernel, the auto rule's reason, the hyperparameter method,
// the observation count): the "fit" block of every report (gpis grasp, gpis rank).
nlohmann::json fit_report(const FittedObject& object);

nlohmann::json grasp_report(const FittedObject& object, const grasp::GraspSpec& spec, const GraspJobResult& result,
                            const GraspJobOptions& options);

// A normals pass's report (gpis contact's normals.pass, gpis grasp's lines[i].normal_pass).
nlohmann::json normal_pass_json(const grasp::NormalPassReport& pass);

// A copy of a report (or of anything holding reports) without its timing fields ("*_seconds"),
// for comparing runs: what remains is identical for the same inputs and seed.
nlohmann::json without_timings(const nlohmann::json& report);

}  // namespace gpis::pipeline
