// run_grasp_job: the evaluation does not depend on its thread count (the Monte Carlo's joint only
// by OpenBLAS's round-off), and the job leaves the caller's OpenMP and BLAS thread counts as they
// were, also when it stops early.
#include <omp.h>

#include <catch2/catch.hpp>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/pipeline/grasp_job.h"
#include "gpis/pipeline/object_fit.h"
#include "gpis/solvers/blas_threads.h"

using namespace gpis::pipeline;
using json = nlohmann::json;

TEST_CASE("run_grasp_job: the same report on 1 and 2 threads and on all cores and the caller's thread counts restored",
          "[pipeline][grasp_job]") {
  FitSettings fs;
  fs.threads = 1;
  const FittedObject fo = fit_object(ObjectSource{"marker", ""}, fs);
  const auto spec = default_grasp(fo, 0.5);
  const int omp_before = omp_get_max_threads();
  const int blas_before = gpis::solvers::blas_threads();
  GraspJobOptions jo;
  jo.samples = 200;
  json reference;
  for (const int threads : {1, 2, 0}) {
    INFO("threads " << threads);
    jo.threads = threads;
    const auto job = run_grasp_job(fo, spec, jo);
    json report = without_timings(grasp_report(fo, spec, job, jo));
    if (reference.is_null()) reference = report;
    // The Monte Carlo block: its counts exactly, its moments to OpenBLAS's round-off (grasp_job.h).
    const json mc = report["monte_carlo"], mc_reference = reference["monte_carlo"];
    for (const char* count : {"samples", "p_force_closure", "p_miss", "p_invalid", "p_no_object"}) CHECK(mc[count] == mc_reference[count]);
    for (const char* moment : {"mean", "variance", "contact_mean", "contact_variance"})
      CHECK(mc[moment].get<double>() == Approx(mc_reference[moment].get<double>()).epsilon(1e-8));
    json expected = reference;
    expected.erase("monte_carlo");
    report.erase("monte_carlo");
    CHECK(report == expected);
    CHECK(omp_get_max_threads() == omp_before);
    CHECK(gpis::solvers::blas_threads() == blas_before);
  }
  // Stopped inside the evaluation: the counts are restored all the same.
  jo.threads = 1;
  jo.cancelled = [] { return true; };
  CHECK_THROWS_AS(run_grasp_job(fo, spec, jo), gpis::Cancelled);
  CHECK(omp_get_max_threads() == omp_before);
  CHECK(gpis::solvers::blas_threads() == blas_before);
  jo.cancelled = nullptr;
  jo.threads = -1;
  CHECK_THROWS_WITH(run_grasp_job(fo, spec, jo), "--threads must be >= 0 (0: one per core)");
}
