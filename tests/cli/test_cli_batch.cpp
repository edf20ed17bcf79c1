// `gpis batch` end to end (issue 8): the same results with 1 thread, 2 threads and under
// `mpirun -np 2`; a run killed mid-way and rerun is complete without duplicates; failed items
// are marked and the batch goes on.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "gpis/pipeline/grasp_job.h"

#include "cli_runner.h"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace gpis::cli_test;

namespace {

std::string gpis_batch(const fs::path& manifest, const fs::path& out, const std::string& flags = "") {
  return gpis_command() + " batch " + quoted(manifest) + " --out " + quoted(out) + " " + flags;
}

// The result lines without timings, in file order.
std::vector<json> results(const fs::path& p) {
  std::vector<json> lines;
  std::istringstream in(slurp(p));
  for (std::string line; std::getline(in, line);) lines.push_back(gpis::pipeline::without_timings(json::parse(line)));
  return lines;
}

std::size_t line_count(const fs::path& p) {
  const std::string s = slurp(p);
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

// Two objects with two grasps each and one object whose file is missing: 6 items.
void write_manifest(const fs::path& path, long samples) {
  std::ofstream(path) << R"({"settings": {"samples": )" << samples << R"(, "restarts": 0},
    "objects": ["circle", "marker", {"data": "missing.csv"}],
    "grasps": ["default", {"candidates": 1, "points": 20}]})";
}

}  // namespace

TEST_CASE("gpis batch: 1 thread, 2 threads and mpirun -np 2 write identical results", "[cli_batch]") {
  const fs::path dir = fresh_dir("batch");
  const fs::path manifest = dir / "m.json";
  write_manifest(manifest, 20);
  const auto one = shell(gpis_batch(manifest, dir / "one.jsonl", "--threads 1 --quiet"));
  INFO(one.err);
  REQUIRE(one.code == 6);  // ran to the end, but items failed: the documented exit code (docs/errors.md)
  CHECK(one.out.find("6 items on 3 objects: ran 6 (2 failed)") != std::string::npos);
  CHECK(one.out.find("(6 lines, 2 failed)") != std::string::npos);
  CHECK(one.out.find("2 item(s) failed") != std::string::npos);
  const auto a = results(dir / "one.jsonl");
  REQUIRE(a.size() == 6);
  for (std::size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i]["item"] == i);  // sorted by item
    CHECK(a[i]["outcome"] == (i < 4 ? "done" : "failed"));
  }
  CHECK(a[4]["error"].get<std::string>().find("missing.csv: cannot open") != std::string::npos);

  const auto two = shell(gpis_batch(manifest, dir / "two.jsonl", "--threads 2 --quiet --json"));
  INFO(two.err);
  REQUIRE(two.code == 6);
  const auto summary = json::parse(two.out);
  CHECK(summary["run"] == 6);
  CHECK(summary["failed"] == 2);
  CHECK(summary["failed_in_results"] == 2);
  CHECK(summary["threads"] == 2);
  CHECK(results(dir / "two.jsonl") == a);

#ifdef GPIS_MPIEXEC
  // Open MPI never frees its start-up state: LeakSanitizer reports ~120 KB in ~3300 blocks even for
  // an MPI hello program, from plugins it has unloaded (so suppressions cannot name them). In the
  // sanitizer build the ranks therefore run without leak detection; ASan and UBSan stay on.
  const char* asan = std::getenv("ASAN_OPTIONS");
  const std::string rank_env = "env ASAN_OPTIONS='" + std::string(asan ? asan : "") + (asan ? ":" : "") + "detect_leaks=0' ";
  const auto mpi = shell(rank_env + "'" + GPIS_MPIEXEC + "' --allow-run-as-root --oversubscribe -np 2 " +
                                gpis_batch(manifest, dir / "mpi.jsonl", "--quiet --json"));
  INFO(mpi.err);
  REQUIRE(mpi.code == 6);
  CHECK(json::parse(mpi.out)["ranks"] == 2);
  CHECK(results(dir / "mpi.jsonl") == a);
#else
  FAIL("this build has no MPI (GPIS_MPIEXEC): the mpirun -np 2 run is not tested; scripts/setup.sh installs libopenmpi-dev");
#endif
}

TEST_CASE("gpis batch: a run killed mid-way and rerun is complete, with no duplicates", "[cli_batch]") {
  const fs::path dir = fresh_dir("batch");
  const fs::path manifest = dir / "m.json", out = dir / "r.jsonl", clean = dir / "clean.jsonl";
  write_manifest(manifest, 60);
  REQUIRE(shell(gpis_batch(manifest, clean, "--quiet")).code == 6);

  // Start a run and SIGKILL it once two items are written.
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string cmd = "exec " + gpis_batch(manifest, out, "--quiet --threads 1") + " >/dev/null 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (line_count(out) < 2 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  REQUIRE(WIFSIGNALED(status));  // killed, not finished
  const std::size_t before = line_count(out);
  REQUIRE(before >= 2);
  REQUIRE(before < 6);
  // And as if the kill had hit a write: half a line at the end.
  { std::ofstream(out, std::ios::app) << R"({"key":"marker/def)"; }

  const auto rerun = shell(gpis_batch(manifest, out));
  INFO(rerun.err);
  REQUIRE(rerun.code == 6);
  CHECK(rerun.err.find("dropped a partial last line") != std::string::npos);
  CHECK(rerun.out.find("skipped " + std::to_string(before) + " already finished") != std::string::npos);
  const auto lines = results(out);
  std::set<std::string> keys;
  for (const auto& l : lines) keys.insert(l["key"].get<std::string>());
  CHECK(keys.size() == lines.size());  // no duplicates
  CHECK(lines == results(clean));      // complete, and the same as an uninterrupted run
  // A third run has nothing left to do.
  const auto again = shell(gpis_batch(manifest, out));
  CHECK(again.code == 6);  // nothing ran, but the results it resumed hold the 2 failed items
  CHECK(again.out.find("(6 lines, 2 failed)") != std::string::npos);
  CHECK(again.out.find("ran 0 (0 failed), skipped 6") != std::string::npos);
  CHECK(results(out) == lines);
}

TEST_CASE("gpis batch: --out of another manifest is refused, --overwrite starts over", "[cli_batch]") {
  const fs::path dir = fresh_dir("batch");
  const fs::path manifest = dir / "m.json", other = dir / "other.json", out = dir / "r.jsonl";
  std::ofstream(manifest) << R"({"settings": {"samples": 0}, "objects": ["circle"]})";
  std::ofstream(other) << R"({"settings": {"samples": 0}, "objects": ["marker"]})";
  REQUIRE(shell(gpis_batch(manifest, out, "--quiet")).code == 0);
  const auto refused = shell(gpis_batch(other, out, "--quiet"));
  CHECK(refused.code == 3);
  CHECK(refused.err == "gpis: error: " + out.string() +
                           ":1: item 'circle/default' is not in this manifest (the output of another batch? use "
                           "another --out or --overwrite)\n");
  CHECK(results(out).size() == 1);  // untouched
  const auto over = shell(gpis_batch(other, out, "--quiet --overwrite"));
  CHECK(over.code == 0);
  const auto lines = results(out);
  REQUIRE(lines.size() == 1);
  CHECK(lines[0]["key"] == "marker/default");
}

TEST_CASE("gpis batch: a result line carries every field of the gpis grasp report", "[cli_batch]") {
  const fs::path dir = fresh_dir("batch");
  const fs::path manifest = dir / "m.json", out = dir / "r.jsonl";
  std::ofstream(manifest) << R"({"settings": {"samples": 20, "restarts": 0}, "objects": ["marker"]})";
  REQUIRE(shell(gpis_batch(manifest, out, "--quiet")).code == 0);
  const auto grasp = shell(gpis_command() + " grasp --object marker --samples 20 --restarts 0 --json");
  REQUIRE(grasp.code == 0);
  const json report = json::parse(grasp.out);
  const json line = json::parse(slurp(out));
  for (auto it = report.begin(); it != report.end(); ++it) CHECK(line.contains(it.key()));
  for (const char* added : {"key", "item", "object_id", "grasp_id", "outcome"}) CHECK(line.contains(added));
  CHECK(line.size() == report.size() + 5);
  // gpis grasp runs BLAS and OpenMP on every core, the batch on one thread per item, so sums
  // differ in the last digits (seen: 1e-11 relative in Q); the values agree far closer than
  // the Monte Carlo error.
  CHECK(line["expected_quality"].get<double>() == Approx(report["expected_quality"].get<double>()).epsilon(1e-6));
  CHECK(line["monte_carlo"]["mean"].get<double>() == Approx(report["monte_carlo"]["mean"].get<double>()).epsilon(1e-4));
  CHECK(line["status"] == report["status"]);
}

TEST_CASE("gpis grasp and fit take the back end and its settings as flags, and the model file keeps them", "[cli_batch]") {
  const fs::path dir = fresh_dir("batch");
  const auto sor = shell(gpis_command() + " grasp --object circle --samples 0 --restarts 0 --solver sor "
                                "--inducing 60 --selection greedy --json");
  INFO(sor.err);
  REQUIRE(sor.code == 0);
  CHECK(json::parse(sor.out)["status"] == "ok");
  const auto bad = shell(gpis_command() + " grasp --object circle --solver sor --selection best");
  CHECK(bad.code == 2);
  CHECK(bad.err.find("--selection: best not in {random,farthest,greedy}") != std::string::npos);
  const fs::path model = dir / "m.json";
  const auto fit = shell(gpis_command() + " fit --data '" + GPIS_SOURCE_DIR +
                                "/tests/cli/corpus/good.csv' --solver cg --cg-tol 1e-7 --max-iter 50 --preconditioner jacobi "
                                "--out " + quoted(model));
  INFO(fit.err);
  REQUIRE(fit.code == 0);
  const json solver = json::parse(slurp(model))["solver"];
  CHECK(solver["type"] == "cg");
  CHECK(solver["tolerance"] == 1e-7);
  CHECK(solver["max_iterations"] == 50);
  CHECK(solver["preconditioner"] == "jacobi");
}
