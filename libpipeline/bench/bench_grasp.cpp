// Benchmark of the main job and of ranking (issue 6 "must reach" targets): `gpis grasp` on a
// 25 x 25 seed object with two lines, the analytic part <= 0.5 s and with 1000 Monte Carlo shapes
// <= 5 s; 1000 candidate grasps on one 2-D object ranked by Q_l <= 10 s on 2 cores.
//
// It calls what `gpis grasp --data FILE` and `gpis rank --data FILE --by ql` call
// (pipeline::fit_object, pipeline::default_grasp, pipeline::run_grasp_job, which times its
// analytic and Monte Carlo parts; object_bounding_box, antipodal_candidates,
// ranking_evaluation_options, rank_candidates). Then it times the analytic part once more
// (warm: the job's call is the process's first of its sizes) and stage by stage, each stage of
// evaluate_grasp called again on the same inputs: the centre of mass (eq. 14, with its 1000
// joint draws), the contact and normal distributions of every line, Q(ḡ) by Ferrari–Canny, the
// Lipschitz bound in both forms (each recomputes Q(ḡ)) and b_loc. Every time is the median over
// the repetitions (all runs are printed too). JSON; {"skipped": ...} when the seed object is absent.
//   bench_grasp [--object NAME] [--samples N] [--candidates N] [--threads N] [--reps R]
//               [--seed S] [seed-objects dir]      (default dir: $GPIS_SHARED_DIR/data/seed-objects,
//                                                   else <repo>/../shared/data/seed-objects)
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gpis/gp/allocator.h"
#include "gpis/grasp/grasp_candidates.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/quality_monte_carlo.h"
#include "gpis/pipeline/grasp_job.h"
#include "gpis/pipeline/object_fit.h"

using namespace gpis;
using Clock = std::chrono::steady_clock;
using json = nlohmann::json;

namespace {

// Wall seconds of f().
double seconds(const std::function<void()>& f) {
  const auto t0 = Clock::now();
  f();
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Per named stage, one time per repetition; reported as median and all runs.
struct Timings {
  std::vector<std::pair<std::string, std::vector<double>>> stages;
  void add(const std::string& name, double s) {
    for (auto& [n, v] : stages)
      if (n == name) {
        v.push_back(s);
        return;
      }
    stages.push_back({name, {s}});
  }
  static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const auto n = v.size();
    return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  }
  json to_json() const {
    json j = json::object();
    for (const auto& [n, v] : stages) j[n] = {{"median", median(v)}, {"runs", v}};
    return j;
  }
};

pipeline::FittedObject fit(const std::string& csv, std::uint64_t seed) {
  // `gpis grasp --data CSV` (one restart, dense). Field by field: g++ 12 saw the aggregate's
  // temporary string as maybe uninitialised (-Werror) once grasp_evaluation.h's inlining changed.
  pipeline::FitSettings settings;
  settings.seed = seed;
  settings.restarts = 1;
  settings.threads = 0;
  settings.solver = solvers::SolverOptions{};
  return pipeline::fit_object({"", csv}, settings);
}

}  // namespace

int main(int argc, char** argv) {
  gp::keep_freed_memory_for_reuse();  // what the gpis binary does first (gpis/gp/allocator.h)
  std::string object = "marker", dir;
  long samples = 1000;
  int candidates = 1000, threads = 2, reps = 3;
  std::uint64_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool more = i + 1 < argc;
    if (a == "--object" && more) object = argv[++i];
    else if (a == "--samples" && more) samples = std::stol(argv[++i]);
    else if (a == "--candidates" && more) candidates = std::stoi(argv[++i]);
    else if (a == "--threads" && more) threads = std::stoi(argv[++i]);
    else if (a == "--reps" && more) reps = std::stoi(argv[++i]);
    else if (a == "--seed" && more) seed = std::stoull(argv[++i]);
    else dir = a;
  }
  if (dir.empty()) {
    const char* env = std::getenv("GPIS_SHARED_DIR");
    const std::string shared = env != nullptr && *env != '\0'
                                   ? std::string(env)
                                   : (std::filesystem::path(__FILE__).parent_path() / "../../../shared").lexically_normal().string();
    dir = shared + "/data/seed-objects";
  }
  const std::string csv = dir + "/" + object + "_observed.csv";
  if (!std::filesystem::exists(csv)) {
    std::cout << json{{"benchmark", "grasp"}, {"skipped", csv + " is absent"}}.dump(2) << "\n";
    return 0;
  }
  json out;
  out["benchmark"] = "grasp";
  out["data"] = csv;
  out["samples"] = samples;
  out["repetitions"] = reps;

  // 1. `gpis grasp --data CSV --samples N --seed S`, then its analytic part stage by stage.
  Timings grasp_t;
  json summary;
  for (int r = 0; r < reps; ++r) {
    pipeline::FittedObject fo;
    grasp_t.add("fit", seconds([&] { fo = fit(csv, seed); }));
    const grasp::GraspSpec spec = pipeline::default_grasp(fo, 0.5);
    pipeline::GraspJobOptions jo;
    jo.samples = samples;
    jo.seed = seed;
    pipeline::GraspJobResult job;
    const double total = seconds([&] { job = pipeline::run_grasp_job(fo, spec, jo); });
    grasp_t.add("job_analytic", job.analytic_seconds);
    grasp_t.add("job_monte_carlo", job.monte_carlo_seconds);
    grasp_t.add("job_total", total);
    grasp_t.add("fit_plus_job", fo.fit_seconds + total);

    // The stages, on the job's own results (EvaluationOptions as run_grasp_job sets them in 2-D).
    const auto& ev = job.evaluation;
    grasp::EvaluationOptions eo;
    eo.seed = jo.seed;
    eo.miss_quality = jo.miss_quality;
    eo.confidence = jo.confidence;
    // The whole analytic part once more, warm (the job's call is the process's first of its sizes).
    grasp_t.add("evaluate_grasp_again", seconds([&] { (void)grasp::evaluate_grasp(*fo.gp, spec, eo); }));
    grasp_t.add("center_of_mass", seconds([&] { (void)grasp::expected_center_of_mass(*fo.gp, spec.workspace, eo); }));
    const Eigen::Index T = grasp::points_per_line(spec, eo);
    grasp_t.add("distributions", seconds([&] {
                  for (const auto& line : spec.lines) (void)grasp::evaluate_line(*fo.gp, spec.workspace, line, T, eo);
                }));
    if (ev.expected_valid) {
      grasp_t.add("ferrari_canny", seconds([&] { (void)grasp::ferrari_canny(ev.expected, eo.quality); }));
      grasp::LipschitzBoundOptions lo;
      lo.quality = eo.quality;
      grasp_t.add("lipschitz_bounds", seconds([&] {
                    (void)grasp::lipschitz_bound(ev.expected, ev.deviations, lo);
                    lo.form = grasp::ContactBoundForm::PaperEq22;
                    (void)grasp::lipschitz_bound(ev.expected, ev.deviations, lo);
                  }));
      grasp_t.add("local_bound", seconds([&] { (void)grasp::local_bound(ev.expected, ev.lines, ev.com, eo); }));
    }
    if (r == 0) {
      summary = {{"status", ev.status}, {"points_per_line", T}, {"observations", fo.gp->data().num_values()},
                 {"Q_expected", ev.expected_quality}, {"Q_l", ev.lower_quality}};
      if (ev.expected_valid) summary["b"] = ev.lipschitz.bound;
      if (ev.local.available) summary["b_loc"] = ev.local.bound;
      if (job.monte_carlo) {
        summary["E_Q"] = job.monte_carlo->mean;
        summary["joint_size"] = job.monte_carlo->joint_size;
      }
    }
  }
  out["grasp"] = summary;
  out["grasp_seconds"] = grasp_t.to_json();

  // 2. `gpis rank --data CSV --candidates N --by ql --threads T --seed S`.
  Timings rank_t;
  json best;
  for (int r = 0; r < reps; ++r) {
    pipeline::FittedObject fo;
    rank_t.add("fit", seconds([&] { fo = fit(csv, seed); }));
    std::vector<grasp::GraspSpec> specs;
    rank_t.add("candidates", seconds([&] {
                 Eigen::Vector2d lo, hi;
                 grasp::object_bounding_box(*fo.gp, fo.workspace, 25, lo, hi);
                 specs = grasp::antipodal_candidates(fo.workspace, lo, hi, candidates, 0.5, seed);
                 for (auto& c : specs) c.points_per_line = 25;  // `gpis rank --points` default
               }));
    grasp::RankOptions ro;
    ro.criterion = grasp::RankCriterion::LowerQuality;
    ro.threads = threads;
    ro.evaluation = grasp::ranking_evaluation_options(seed);
    ro.screen = grasp::default_screen(ro.criterion, 2);  // as `gpis rank`: the best 100 at the screen's budget again
    std::vector<grasp::RankedCandidate> ranked;
    const double s = seconds([&] { ranked = grasp::rank_candidates(*fo.gp, specs, ro); });
    rank_t.add("rank", s);
    rank_t.add("fit_plus_rank", fo.fit_seconds + s);
    if (r == 0) best = {{"index", ranked.front().index}, {"score", ranked.front().score}};
  }
  out["rank"] = {{"candidates", candidates}, {"threads", threads}, {"criterion", "ql"}, {"best", best}};
  out["rank_seconds"] = rank_t.to_json();
  std::cout << out.dump(2) << std::endl;
  return 0;
}
