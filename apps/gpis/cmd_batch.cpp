// `gpis batch MANIFEST`: many objects × grasps (issue 8). Each object is fitted once, its
// grasps run across --threads threads, and under `mpirun -np K` the objects are handed out to
// the ranks dynamically (batch_mpi.cpp). Results: JSON Lines, one `gpis grasp` report per
// item, restartable (pipeline/result_log.h). Failed items are marked and the batch goes on.
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "batch_cli.h"
#include "command.h"
#include "gpis/error.h"

namespace gpis::app::batch {

ProgressPrinter::ProgressPrinter(const pipeline::BatchProgress& progress, bool quiet)
    : progress_(progress), quiet_(quiet), terminal_(::isatty(2) == 1), last_(std::chrono::steady_clock::now()) {}

void ProgressPrinter::tick() {
  if (quiet_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (terminal_ ? 0.5 : 30.0)) return;
  last_ = now;
  std::fprintf(stderr, terminal_ ? "\rgpis batch: %s   " : "gpis batch: %s\n", progress_.line().c_str());
  std::fflush(stderr);
}

void ProgressPrinter::finish() {
  if (quiet_ || !terminal_) return;
  std::fprintf(stderr, "\rgpis batch: %s   \n", progress_.line().c_str());
}

int finish_batch(const BatchArgs& args, const pipeline::Manifest& manifest, pipeline::ResultLog& log,
                 const pipeline::BatchProgress& progress, std::size_t skipped, int ranks) {
  const std::size_t lines = log.finalize();
  const double seconds = progress.seconds();
  const double rate = seconds > 0 ? static_cast<double>(progress.done()) / seconds : 0.0;
  const std::size_t failed_total = progress.failed() + log.recovered_failed();
  if (args.json) {
    nlohmann::json j{{"manifest", args.manifest}, {"out", args.out}, {"items", manifest.items.size()},
                     {"objects", manifest.objects.size()}, {"run", progress.done()}, {"failed", progress.failed()}, {"failed_in_results", failed_total},
                     {"skipped", skipped}, {"lines", lines}, {"seconds", seconds}, {"items_per_second", rate},
                     {"threads", args.threads}, {"ranks", ranks}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "gpis batch: " << manifest.items.size() << " items on " << manifest.objects.size() << " objects: ran "
              << progress.done() << " (" << progress.failed() << " failed), skipped " << skipped
              << " already finished; " << seconds << " s, " << rate << " items/s on " << ranks << " rank(s) x "
              << args.threads << " thread(s)\n  results: " << args.out << " (" << lines << " lines, " << failed_total
              << " failed)\n";
    if (failed_total > 0)
      std::cout << "  " << failed_total << " item(s) failed: see their \"error\" in the results; exit code "
                << kExitItemsFailed << "\n";
  }
  return failed_total > 0 ? kExitItemsFailed : 0;
}

int launched_ranks() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS"}) {
    if (const char* v = std::getenv(name)) {
      const int n = std::atoi(v);
      if (n >= 1) return n;
    }
  }
  return 1;
}

namespace {

int run_local(const BatchArgs& a) {
  const auto manifest = pipeline::read_manifest(a.manifest);
  pipeline::ResultLog log(a.out, manifest, a.overwrite);
  if (log.truncated_bytes() > 0 && !a.quiet)
    std::fprintf(stderr, "gpis batch: %s: dropped a partial last line (%zu bytes) of an interrupted run\n", a.out.c_str(),
                 log.truncated_bytes());
  pipeline::ManifestSource source(manifest, &log);
  pipeline::BatchProgress progress(source.pending_items());
  pipeline::LogSink sink(log, progress);
  ProgressPrinter printer(progress, a.quiet);
  std::exception_ptr failure;
  std::atomic<bool> finished{false};
  std::thread worker([&] {
    try {
      pipeline::run_worker(manifest, source, sink, {a.threads});
    } catch (...) {
      failure = std::current_exception();
    }
    finished = true;
  });
  while (!finished) {
    printer.tick();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  worker.join();
  if (failure) std::rethrow_exception(failure);
  printer.finish();
  return finish_batch(a, manifest, log, progress, log.recovered(), 1);
}

int run_batch(const BatchArgs& a) {
  if (a.threads < 1) throw usage_error("--threads must be >= 1");
  const int ranks = launched_ranks();
  if (ranks > 1) {
#ifdef GPIS_HAVE_MPI
    return run_batch_mpi(a);
#else
    throw usage_error("this gpis was built without MPI but runs as one of " + std::to_string(ranks) +
                      " MPI ranks (each would run the whole batch); install libopenmpi-dev and rebuild, or run without mpirun");
#endif
  }
  return run_local(a);
}

CommandRegistration batch_registration{
    "batch",
    "Evaluate many objects x grasps from a JSON manifest: JSON Lines results, threads, MPI, restartable",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<BatchArgs>();
      sub.footer(
          "MANIFEST (JSON): {\"settings\": {\"samples\", \"seed\", \"restarts\", \"friction\", \"miss_quality\", "
          "\"confidence\", \"solver\", \"kernel\"}, \"objects\": [\"marker\", {\"name\"|\"data\": ..., \"id\", \"grasps\"}], \"grasps\": "
          "[\"default\", {\"file\"}, {\"grasp\": {...}}, {\"candidates\": N, \"seed\", \"points\"}]} (docs/batch.md).\n"
          "Each result line is the `gpis grasp --json` report plus key, item, object_id, grasp_id, outcome "
          "(done|failed) and error. Rerunning with the same --out skips finished items.\n"
          "MPI: mpirun -np K gpis batch MANIFEST --out FILE (objects handed out dynamically; rank 0 writes).");
      sub.add_option("manifest", a->manifest, "the batch manifest (JSON)")->required()->type_name("MANIFEST");
      sub.add_option("--out", a->out, "results, JSON Lines (resumed if it exists)")->required()->type_name("FILE.jsonl");
      sub.add_option("--threads", a->threads, "worker threads per process (default 1)")->type_name("N");
      sub.add_flag("--overwrite", a->overwrite, "discard the results already in --out instead of resuming");
      sub.add_flag("--quiet", a->quiet, "no progress on stderr");
      sub.add_flag("--json", a->json, "print the summary as JSON");
      return [a] { return run_batch(*a); };
    }};

}  // namespace
}  // namespace gpis::app::batch
