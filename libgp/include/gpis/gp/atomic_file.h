#pragma once
// Output files that appear whole or not at all: the contents go to
// "<path>.tmp.<pid>", which is renamed onto <path> only by commit(). If the
// writer is destroyed without commit() (an exception, an early return), the
// temporary file is removed, so a failed command leaves no half-written output.
#include <fstream>
#include <string>

namespace gpis::gp {

class AtomicFile {
 public:
  // Creates the temporary file; throws gpis::Error (Io) naming the path.
  explicit AtomicFile(std::string path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();  // removes the temporary file unless committed

  std::ostream& stream() { return out_; }
  // Flushes, syncs and renames the temporary file onto the target. Throws
  // gpis::Error (Io) naming the path on any failure (the temporary is removed).
  void commit();

  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return temp_path_; }
  bool committed() const { return committed_; }

 private:
  void discard() noexcept;
  std::string path_, temp_path_;
  int registry_slot_ = -1;  // slot in the interrupt-cleanup registry, -1 if none
  std::ofstream out_;
  bool committed_ = false;
};

// AtomicFile in one call.
void write_file_atomically(const std::string& path, const std::string& contents);

// Before slow work: throws gpis::Error (Io) naming `path` and `flag` when an output could not be
// written there (the path is empty or a directory, or its folder is missing or not writable).
void check_output_target(const std::string& path, const std::string& flag);

// ---- Interrupted runs (SIGINT, SIGTERM, SIGHUP)
// Every open AtomicFile's temporary path is kept in a small fixed registry
// (registered on open, unregistered on commit or discard). A signal handler
// cannot run destructors, so it calls remove_temporary_files(), which only
// unlink()s the registered paths: async-signal-safe, no allocation, no locks.
void remove_temporary_files() noexcept;
// Installs a SIGINT/SIGTERM/SIGHUP handler (signals already ignored stay ignored) that removes the registered temporary
// files, restores the default action and re-raises the signal (so the process
// still dies of it and the parent sees the signal).
void install_interrupt_cleanup();

}  // namespace gpis::gp
