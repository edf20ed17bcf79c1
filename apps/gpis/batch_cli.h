#pragma once
// `gpis batch` pieces shared by the single-process path (cmd_batch.cpp) and the MPI path
// (batch_mpi.cpp, built when MPI is found).
#include <chrono>
#include <string>

#include "gpis/pipeline/batch.h"

namespace gpis::app::batch {

struct BatchArgs {
  std::string manifest, out;
  int threads = 1;
  bool overwrite = false, quiet = false, json = false;
};

// Progress on stderr: a live line on a terminal, else a line every 30 s; nothing when quiet.
class ProgressPrinter {
 public:
  ProgressPrinter(const pipeline::BatchProgress& progress, bool quiet);
  void tick();    // call often; prints when due
  void finish();  // the last line
 private:
  const pipeline::BatchProgress& progress_;
  bool quiet_, terminal_;
  std::chrono::steady_clock::time_point last_;
};

// Exit code of a batch that ran to the end but whose results hold failed items (docs/errors.md).
constexpr int kExitItemsFailed = 6;

// Sorts the results (ResultLog::finalize) and prints the summary (text, or JSON with --json).
// Returns 0, or kExitItemsFailed when any item of the results (this run's or a resumed run's) failed.
int finish_batch(const BatchArgs& args, const pipeline::Manifest& manifest, pipeline::ResultLog& log,
                 const pipeline::BatchProgress& progress, std::size_t skipped, int ranks);

// The number of ranks the process was launched as (OpenMPI, MPICH/PMI and PMIx variables), 1 if none.
int launched_ranks();

#ifdef GPIS_HAVE_MPI
int run_batch_mpi(const BatchArgs& args);
#endif

}  // namespace gpis::app::batch
