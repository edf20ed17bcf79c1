// `mpirun -np K gpis batch MANIFEST --out FILE` (issue 8, item 3). Every rank reads the
// manifest; rank 0 owns the results file and hands out objects on request, one at a time
// (dynamic load balance: a rank asks for its next object when its threads run dry). Rank 0
// also works: its --threads threads draw from the same dispenser, while its main thread serves
// the other ranks (MPI calls only there; worker ranks serialise theirs with a mutex,
// MPI_THREAD_SERIALIZED). Results travel to rank 0, which appends them as they come and sorts
// the file by item at the end (deterministic order).
#ifdef GPIS_HAVE_MPI
#include <mpi.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "batch_cli.h"
#include "gpis/error.h"

namespace gpis::app::batch {
namespace {

enum Tag : int { kRequest = 1, kAssign = 2, kResult = 3, kDone = 4 };

std::mutex& mpi_mutex() {
  static std::mutex m;
  return m;
}

// MPI_Init_thread / MPI_Finalize around the run, whatever way it ends.
struct MpiSession {
  int rank = 0, size = 1;
  MpiSession() {
    int provided = 0;
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
    if (provided < MPI_THREAD_SERIALIZED) {
      MPI_Finalize();
      throw usage_error("the MPI library does not support MPI_THREAD_SERIALIZED (needed for --threads with MPI)");
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
  }
  ~MpiSession() {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
  // A barrier that sleeps instead of spinning, so a rank that is done leaves its core to the others.
  static void quiet_barrier() {
    MPI_Request request;
    MPI_Ibarrier(MPI_COMM_WORLD, &request);
    for (int done = 0;;) {
      MPI_Test(&request, &done, MPI_STATUS_IGNORE);
      if (done) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
};

// Worker ranks: ask rank 0 for the next object.
class RemoteSource final : public pipeline::WorkSource {
 public:
  std::optional<pipeline::ObjectAssignment> next() override {
    std::lock_guard<std::mutex> lock(mpi_mutex());
    int request = 0;
    MPI_Send(&request, 1, MPI_INT, 0, kRequest, MPI_COMM_WORLD);
    MPI_Status status;
    MPI_Probe(0, kAssign, MPI_COMM_WORLD, &status);
    int n = 0;
    MPI_Get_count(&status, MPI_LONG_LONG, &n);
    std::vector<long long> message(static_cast<std::size_t>(n));
    MPI_Recv(message.data(), n, MPI_LONG_LONG, 0, kAssign, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (message.empty()) return std::nullopt;
    pipeline::ObjectAssignment a;
    a.object = static_cast<std::size_t>(message[0]);
    for (std::size_t i = 1; i < message.size(); ++i) a.items.push_back(static_cast<std::size_t>(message[i]));
    return a;
  }
};

// Worker ranks: send each result line to rank 0 (item number first, 8 bytes).
class RemoteSink final : public pipeline::ResultSink {
 public:
  void deliver(std::size_t item, const std::string& line) override {
    std::vector<char> message(sizeof(std::uint64_t) + line.size());
    const std::uint64_t index = item;
    std::memcpy(message.data(), &index, sizeof index);
    std::memcpy(message.data() + sizeof index, line.data(), line.size());
    std::lock_guard<std::mutex> lock(mpi_mutex());
    MPI_Send(message.data(), static_cast<int>(message.size()), MPI_CHAR, 0, kResult, MPI_COMM_WORLD);
  }
};

// Rank 0's main thread: serve requests and results until every other rank is done and the
// local workers have finished.
void serve(int ranks, pipeline::WorkSource& source, pipeline::ResultSink& sink, const std::atomic<bool>& local_done,
           ProgressPrinter& printer) {
  int active = ranks - 1;
  while (active > 0 || !local_done) {
    int flag = 0;
    MPI_Status status;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
    if (!flag) {
      printer.tick();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      continue;
    }
    const int from = status.MPI_SOURCE;
    switch (status.MPI_TAG) {
      case kRequest: {
        int request = 0;
        MPI_Recv(&request, 1, MPI_INT, from, kRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        std::vector<long long> message;
        if (auto a = source.next()) {
          message.push_back(static_cast<long long>(a->object));
          for (std::size_t item : a->items) message.push_back(static_cast<long long>(item));
        }
        MPI_Send(message.data(), static_cast<int>(message.size()), MPI_LONG_LONG, from, kAssign, MPI_COMM_WORLD);
        break;
      }
      case kResult: {
        int n = 0;
        MPI_Get_count(&status, MPI_CHAR, &n);
        std::vector<char> message(static_cast<std::size_t>(n));
        MPI_Recv(message.data(), n, MPI_CHAR, from, kResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        std::uint64_t item = 0;
        if (message.size() < sizeof item) throw std::runtime_error("a malformed result message from rank " + std::to_string(from));
        std::memcpy(&item, message.data(), sizeof item);
        sink.deliver(static_cast<std::size_t>(item), std::string(message.data() + sizeof item, message.size() - sizeof item));
        break;
      }
      case kDone: {
        int done = 0;
        MPI_Recv(&done, 1, MPI_INT, from, kDone, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        --active;
        break;
      }
      default: throw std::runtime_error("an unexpected MPI message (tag " + std::to_string(status.MPI_TAG) + ")");
    }
  }
}

}  // namespace

int run_batch_mpi(const BatchArgs& a) {
  MpiSession mpi;
  // Set-up on every rank, then agree: an error anywhere ends every rank (never a hang).
  std::optional<pipeline::Manifest> manifest;
  std::unique_ptr<pipeline::ResultLog> log;
  std::exception_ptr setup_error;
  int code = 0;
  try {
    manifest = pipeline::read_manifest(a.manifest);
    if (mpi.rank == 0) log = std::make_unique<pipeline::ResultLog>(a.out, *manifest, a.overwrite);
  } catch (const Error& e) {
    setup_error = std::current_exception();
    code = exit_code(e.category());
  }
  int worst = 0, root_code = code;
  MPI_Allreduce(&code, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  MPI_Bcast(&root_code, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (worst != 0) {
    // Rank 0's error is printed once; another rank's only when rank 0 had none.
    if (setup_error && (mpi.rank == 0 || root_code == 0)) std::rethrow_exception(setup_error);
    return worst;
  }

  if (mpi.rank != 0) {
    RemoteSource source;
    RemoteSink sink;
    pipeline::run_worker(*manifest, source, sink, {a.threads});
    {
      std::lock_guard<std::mutex> lock(mpi_mutex());
      int done = 1;
      MPI_Send(&done, 1, MPI_INT, 0, kDone, MPI_COMM_WORLD);
    }
    MpiSession::quiet_barrier();
    return 0;
  }

  if (log->truncated_bytes() > 0 && !a.quiet)
    std::fprintf(stderr, "gpis batch: %s: dropped a partial last line (%zu bytes) of an interrupted run\n", a.out.c_str(),
                 log->truncated_bytes());
  pipeline::ManifestSource source(*manifest, log.get(), mpi.size);
  pipeline::BatchProgress progress(source.pending_items());
  pipeline::LogSink sink(*log, progress);
  ProgressPrinter printer(progress, a.quiet);
  std::exception_ptr failure;
  std::atomic<bool> local_done{false};
  std::thread local([&] {
    try {
      pipeline::run_worker(*manifest, source, sink, {a.threads});
    } catch (...) {
      failure = std::current_exception();
    }
    local_done = true;
  });
  try {
    serve(mpi.size, source, sink, local_done, printer);
  } catch (const std::exception& e) {
    // Rank 0 cannot go on (e.g. the results file cannot be written): end every rank now.
    std::fprintf(stderr, "gpis: error: %s\n", e.what());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, 5);
  }
  local.join();
  if (failure) {
    try {
      std::rethrow_exception(failure);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "gpis: error: %s\n", e.what());
      std::fflush(stderr);
      MPI_Abort(MPI_COMM_WORLD, 5);
    }
  }
  printer.finish();
  const int result = finish_batch(a, *manifest, *log, progress, log->recovered(), mpi.size);
  MpiSession::quiet_barrier();
  return result;
}

}  // namespace gpis::app::batch
#endif  // GPIS_HAVE_MPI
