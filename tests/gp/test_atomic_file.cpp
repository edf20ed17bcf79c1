// Output files appear whole or not at all: write to <path>.tmp.<pid>, rename on
// commit, remove the temporary on any failure.
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "gpis/gp/atomic_file.h"

namespace fs = std::filesystem;
using gpis::gp::AtomicFile;
using gpis::gp::write_file_atomically;
using gpis::cli_test::fresh_dir;
using gpis::cli_test::scratch_root;
using gpis::cli_test::slurp;

namespace {

int entries(const fs::path& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

}  // namespace

TEST_CASE("commit renames the temporary onto the target", "[atomic]") {
  const fs::path dir = fresh_dir("commit");
  const std::string target = (dir / "out.txt").string();
  {
    AtomicFile file(target);
    CHECK(file.temp_path() == target + ".tmp." + std::to_string(::getpid()));
    file.stream() << "hello\n" << 42 << "\n";
    CHECK(fs::exists(file.temp_path()));
    CHECK_FALSE(fs::exists(target));  // nothing visible before commit
    file.commit();
    CHECK(file.committed());
  }
  CHECK(slurp(target) == "hello\n42\n");
  CHECK(entries(dir) == 1);  // no temporary left

  // Overwriting replaces the whole contents.
  write_file_atomically(target, "second");
  CHECK(slurp(target) == "second");
  CHECK(entries(dir) == 1);
}

TEST_CASE("without commit, nothing is left and an old target is untouched", "[atomic]") {
  const fs::path dir = fresh_dir("abandon");
  const std::string target = (dir / "out.txt").string();
  try {
    AtomicFile file(target);
    file.stream() << "half a result";
    throw std::runtime_error("the computation failed");
  } catch (const std::runtime_error&) {
  }
  CHECK(entries(dir) == 0);

  write_file_atomically(target, "old");
  try {
    AtomicFile file(target);
    file.stream() << "new but incomplete";
    throw std::runtime_error("the computation failed");
  } catch (const std::runtime_error&) {
  }
  CHECK(slurp(target) == "old");
  CHECK(entries(dir) == 1);
}

TEST_CASE("unwritable targets are Io errors naming the path", "[atomic]") {
  const fs::path dir = fresh_dir("errors");
  // A directory that does not exist: the temporary cannot be created.
  const std::string missing = (dir / "no_such_dir" / "out.txt").string();
  try {
    AtomicFile file(missing);
    FAIL("no error for " << missing);
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Io);
    CHECK(std::string(e.what()).rfind(missing + ": cannot create", 0) == 0);
  }
  // The target is a directory: the rename fails, and the temporary is removed.
  const fs::path as_dir = dir / "is_a_dir";
  fs::create_directories(as_dir / "inside");
  try {
    write_file_atomically(as_dir.string(), "x");
    FAIL("no error for a directory target");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Io);
    CHECK(std::string(e.what()).rfind(as_dir.string() + ": cannot rename", 0) == 0);
  }
  CHECK(entries(dir) == 1);  // only the directory itself
  CHECK(fs::is_directory(as_dir / "inside"));
}

TEST_CASE("check_output_target refuses, before any work, what AtomicFile could not write", "[atomic]") {
  const fs::path dir = fresh_dir("check");
  auto message_of = [](const std::string& path, const std::string& flag) -> std::string {
    try {
      gpis::gp::check_output_target(path, flag);
    } catch (const gpis::Error& e) {
      CHECK(e.category() == gpis::ErrorCategory::Io);
      return e.what();
    }
    return "";
  };
  CHECK(message_of((dir / "out.json").string(), "--out").empty());  // a new file in a writable folder
  std::ofstream(dir / "old.json") << "{}";
  CHECK(message_of((dir / "old.json").string(), "--out").empty());  // an existing file is replaced
  CHECK(message_of("relative.json", "--out").empty());                // the working folder
  CHECK(message_of(dir.string(), "--out") == dir.string() + ": is a directory (expected a file name for --out)");
  const std::string missing = (dir / "no_such_dir" / "p.png").string();
  CHECK(message_of(missing, "--plot") == missing + ": folder " + (dir / "no_such_dir").string() +
                                             " does not exist (expected an existing folder for --plot)");
  CHECK(message_of("", "--out") == "--out: empty output path (expected a file name)");
  CHECK(entries(dir) == 1);  // nothing was created
}

// A signal while an AtomicFile is open: the handler of install_interrupt_cleanup()
// unlinks the registered temporary and re-raises, so the process still dies of
// the signal and leaves neither the target nor the temporary. A forked child
// opens the file, writes part of it, tells the parent through a pipe, and waits.
TEST_CASE("SIGINT/SIGTERM with an open AtomicFile leave no temporary", "[atomic][signal]") {
  for (int signal_number : {SIGINT, SIGTERM}) {
    INFO("signal " << signal_number);
    const fs::path dir = fresh_dir("signal_" + std::to_string(signal_number));
    const fs::path target = dir / "out.json";
    int ready[2];
    REQUIRE(::pipe(ready) == 0);
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      ::close(ready[0]);
      gpis::gp::install_interrupt_cleanup();
      AtomicFile file(target.string());
      file.stream() << "{\"half\": ";
      file.stream().flush();
      const char byte = 'r';
      if (::write(ready[1], &byte, 1) != 1) ::_exit(10);
      for (;;) ::pause();  // until the signal ends the process
    }
    ::close(ready[1]);
    char byte = 0;
    REQUIRE(::read(ready[0], &byte, 1) == 1);
    ::close(ready[0]);
    CHECK(entries(dir) == 1);  // the temporary exists while the child waits
    REQUIRE(::kill(child, signal_number) == 0);
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    CHECK(WIFSIGNALED(status));
    CHECK(WTERMSIG(status) == signal_number);
    CHECK(entries(dir) == 0);
  }
}

// Committed and discarded files leave the registry, so a later signal removes
// nothing that belongs to the caller (the committed target survives).
TEST_CASE("remove_temporary_files spares committed targets", "[atomic][signal]") {
  const fs::path dir = fresh_dir("registry");
  {
    AtomicFile file((dir / "kept.txt").string());
    file.stream() << "kept";
    file.commit();
  }
  { AtomicFile dropped((dir / "dropped.txt").string()); }
  AtomicFile open_file((dir / "open.txt").string());
  CHECK(entries(dir) == 2);  // kept.txt and open.txt's temporary
  gpis::gp::remove_temporary_files();
  CHECK(entries(dir) == 1);
  CHECK(fs::exists(dir / "kept.txt"));
}
