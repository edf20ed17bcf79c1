#pragma once
// The tests' one harness: a scratch folder per test process, folders of a test's own in it,
// whole-file reads, and runs of `gpis` (or any shell command) with the exit code, stdout and
// stderr captured. (Used by every test folder, not only tests/cli.)
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

namespace gpis::cli_test {

namespace fs = std::filesystem;

struct Result {
  int code = -1;  // the exit code; -1 when the command did not exit normally (a signal)
  std::string out, err;
};

// This process's scratch folder, created on first use and removed when the process exits.
inline const fs::path& scratch_root() {
  struct Scratch {
    fs::path dir = fs::temp_directory_path() / ("gpis_test_cli_" + std::to_string(::getpid()));
    Scratch() { fs::create_directories(dir); }
    ~Scratch() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  };
  static const Scratch scratch;
  return scratch.dir;
}

// An empty folder scratch_root()/name (emptied if it exists).
inline fs::path fresh_dir(const std::string& name) {
  const fs::path d = scratch_root() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A folder of its own in the scratch folder for as long as it lives (emptied when made, removed
// when it goes out of scope); `name` defaults to a fresh "tmp<k>".
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name = "") : path(fresh_dir(name.empty() ? next_name() : name)) {}
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return (path / name).string(); }

 private:
  static std::string next_name() {
    static int count = 0;
    return "tmp" + std::to_string(count++);
  }
};

// The whole file; empty when it cannot be read.
inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The names in a folder (files and folders, not recursive).
inline std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

inline void write_file(const fs::path& p, const std::string& contents) {
  std::ofstream(p, std::ios::binary) << contents;
}

// A path quoted for /bin/sh.
inline std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

// Runs `command` with /bin/sh, stdout and stderr captured through files in the scratch folder.
inline Result shell(const std::string& command) {
  const fs::path out = scratch_root() / "stdout.txt", err = scratch_root() / "stderr.txt";
  const int status = std::system((command + " >" + quoted(out) + " 2>" + quoted(err)).c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

#ifdef GPIS_EXE  // the test folders that run the tool (tests/CMakeLists.txt defines it)
// The gpis executable under test, quoted.
inline std::string gpis_command() { return quoted(GPIS_EXE); }

// Runs `gpis <args>`.
inline Result run_gpis(const std::string& args) { return shell(gpis_command() + " " + args); }
#endif

}  // namespace gpis::cli_test
