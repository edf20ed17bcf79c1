// Reliability of the `gpis` tool: an interrupted run leaves nothing behind,
// and the same inputs and --seed give byte-identical JSON (across runs and
// across thread counts).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_runner.h"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace gpis::cli_test;

namespace {

// Noisy signed distances to an ellipse at n points on a jittered grid (fixed
// seed), enough data that an optimising fit with many restarts runs for seconds.
std::string ellipse_csv(int per_axis) {
  std::ostringstream s;
  s.precision(17);
  s << "x,y,f,noise\n";
  unsigned state = 12345;
  auto uniform = [&] {
    state = state * 1664525u + 1013904223u;
    return static_cast<double>(state >> 8) / 16777216.0;
  };
  for (int i = 0; i < per_axis; ++i) {
    for (int j = 0; j < per_axis; ++j) {
      const double x = -2.0 + 4.0 * (i + 0.3 * uniform()) / per_axis, y = -2.0 + 4.0 * (j + 0.3 * uniform()) / per_axis;
      s << x << "," << y << "," << std::hypot(x / 1.5, y) - 1.0 + 0.01 * (uniform() - 0.5) << ",0.0001\n";
    }
  }
  return s.str();
}

// Starts gpis with the given arguments (no shell), stdout/stderr to files.
pid_t spawn_gpis(const std::vector<std::string>& args, const fs::path& out, const fs::path& err) {
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  std::vector<char*> argv;
  std::string exe = GPIS_EXE;
  argv.push_back(exe.data());
  std::vector<std::string> copy = args;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  if (!std::freopen(out.c_str(), "w", stdout) || !std::freopen(err.c_str(), "w", stderr)) ::_exit(126);
  ::execv(exe.c_str(), argv.data());
  ::_exit(127);
}

int run_gpis(const std::vector<std::string>& args, const fs::path& out, const fs::path& err) {
  const pid_t pid = spawn_gpis(args, out, err);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The JSON with every timing field ("seconds", wall-clock) removed, re-dumped.
std::string without_timings(const std::string& text) {
  json j = json::parse(text);
  std::vector<json*> stack{&j};
  while (!stack.empty()) {
    json* node = stack.back();
    stack.pop_back();
    if (node->is_object()) {
      node->erase("seconds");
      for (auto& [key, value] : node->items()) stack.push_back(&value);
    } else if (node->is_array()) {
      for (auto& value : *node) stack.push_back(&value);
    }
  }
  return j.dump();
}

}  // namespace

TEST_CASE("SIGINT/SIGTERM during gpis fit --optimize leave no output and no temporary", "[cli][signal]") {
  for (int signal_number : {SIGINT, SIGTERM}) {
    INFO("signal " << signal_number);
    const fs::path dir = fresh_dir("signal_" + std::to_string(signal_number));
    std::ofstream(dir / "obs.csv") << ellipse_csv(14);
    const fs::path out = scratch_root() / "signal.out", err = scratch_root() / "signal.err";
    const auto start = std::chrono::steady_clock::now();
    const pid_t pid = spawn_gpis({"fit", "--data", (dir / "obs.csv").string(), "--optimize", "--restarts", "200",
                                  "--threads", "1", "--out", (dir / "model.json").string()},
                                 out, err);
    REQUIRE(pid > 0);
    // Mid-run: long after start-up (CSV read, first fit), long before 200 restarts end.
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    int status = 0;
    const bool still_running = ::waitpid(pid, &status, WNOHANG) == 0;
    INFO("stderr: " << slurp(err));
    REQUIRE(still_running);  // else the fit was too short to interrupt: make the data larger
    REQUIRE(::kill(pid, signal_number) == 0);
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    INFO("ran " << seconds << " s");
    CHECK(WIFSIGNALED(status));
    CHECK(WTERMSIG(status) == signal_number);
    CHECK(listing(dir) == std::set<std::string>{"obs.csv"});
  }
}

TEST_CASE("same inputs and --seed give byte-identical JSON, across runs and thread counts", "[cli][determinism]") {
  // Compared with the "seconds" (wall-clock) fields removed; everything else byte for byte.
  const fs::path dir = fresh_dir("determinism");
  std::ofstream(dir / "obs.csv") << ellipse_csv(6);
  const fs::path err = dir / "stderr.txt";
  std::vector<std::string> summaries, models;
  for (const std::string threads : {"1", "1", "2", "2"}) {
    const fs::path out = dir / "stdout.json", model = dir / "model.json";
    REQUIRE(run_gpis({"fit", "--data", (dir / "obs.csv").string(), "--optimize", "--restarts", "4", "--seed", "3",
                      "--threads", threads, "--json", "--out", model.string()},
                     out, err) == 0);
    summaries.push_back(without_timings(slurp(out)));
    models.push_back(without_timings(slurp(model)));
  }
  for (std::size_t k = 1; k < summaries.size(); ++k) {
    INFO("run " << k << " (threads " << (k < 2 ? 1 : 2) << ")");
    CHECK(summaries[k] == summaries[0]);
    CHECK(models[k] == models[0]);
  }
  // A different seed changes the random starts (the comparison can see a difference).
  REQUIRE(run_gpis({"fit", "--data", (dir / "obs.csv").string(), "--optimize", "--restarts", "4", "--seed", "4",
                    "--threads", "1", "--json", "--out", (dir / "model4.json").string()},
                   dir / "stdout4.json", err) == 0);
  CHECK(without_timings(slurp(dir / "stdout4.json")) != summaries[0]);

  std::vector<std::string> demos;
  for (int run = 0; run < 2; ++run) {
    REQUIRE(run_gpis({"demo", "--restarts", "2", "--seed", "5", "--json"}, dir / "demo.json", err) == 0);
    demos.push_back(without_timings(slurp(dir / "demo.json")));
  }
  CHECK(demos[1] == demos[0]);
}
