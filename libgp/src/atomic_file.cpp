// Write-then-rename output files (see atomic_file.h).
#include "gpis/gp/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>

#include "gpis/error.h"

namespace gpis::gp {
namespace {
std::string reason() { return std::strerror(errno); }

// The interrupt-cleanup registry: fixed storage so the signal handler neither
// allocates nor locks. A slot is Free, Claimed (its path being copied) or Live
// (the handler may unlink it). std::atomic<int> is lock-free, so safe in a handler.
constexpr int kFree = 0, kClaimed = 1, kLive = 2;
constexpr std::size_t kSlots = 32, kPathBytes = 4096;
std::array<std::atomic<int>, kSlots> slot_state{};
std::array<std::array<char, kPathBytes>, kSlots> slot_path{};

// Returns the slot, or -1 when the registry is full or the path too long (that
// file is then only cleaned up by the destructor, not on a signal).
int register_temporary(const std::string& path) noexcept {
  if (path.size() >= kPathBytes) return -1;
  for (std::size_t i = 0; i < kSlots; ++i) {
    int expected = kFree;
    if (slot_state[i].compare_exchange_strong(expected, kClaimed)) {
      std::memcpy(slot_path[i].data(), path.c_str(), path.size() + 1);
      slot_state[i].store(kLive);
      return static_cast<int>(i);
    }
  }
  return -1;
}

void unregister_temporary(int slot) noexcept {
  if (slot >= 0) slot_state[static_cast<std::size_t>(slot)].store(kFree);
}

extern "C" void remove_temporaries_and_reraise(int signal_number) {
  remove_temporary_files();
  std::signal(signal_number, SIG_DFL);
  std::raise(signal_number);
}
}  // namespace

void remove_temporary_files() noexcept {
  for (std::size_t i = 0; i < kSlots; ++i) {
    if (slot_state[i].load() == kLive) ::unlink(slot_path[i].data());
  }
}

void install_interrupt_cleanup() {
  struct sigaction action {};
  action.sa_handler = remove_temporaries_and_reraise;
  sigemptyset(&action.sa_mask);
  action.sa_flags = 0;
  for (int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction previous {};
    // A signal the parent set to be ignored (nohup, a background job's SIGINT) stays ignored.
    if (::sigaction(signal_number, nullptr, &previous) == 0 && previous.sa_handler == SIG_IGN) continue;
    ::sigaction(signal_number, &action, nullptr);
  }
}

AtomicFile::AtomicFile(std::string path)
    : path_(std::move(path)), temp_path_(path_ + ".tmp." + std::to_string(::getpid())) {
  if (path_.empty()) throw io_error("empty output path (expected a file name)");
  errno = 0;
  registry_slot_ = register_temporary(temp_path_);  // before the file exists: no window without cleanup
  out_.open(temp_path_, std::ios::binary | std::ios::trunc);
  if (!out_) {
    unregister_temporary(registry_slot_);
    const std::string why = errno != 0 ? reason() : "cannot open";
    throw io_error(located(path_, 0, "cannot create the temporary file " + temp_path_ + ": " + why +
                                         " (expected a writable directory)"));
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) discard();
}

void AtomicFile::discard() noexcept {
  if (out_.is_open()) out_.close();
  std::remove(temp_path_.c_str());
  unregister_temporary(registry_slot_);
  registry_slot_ = -1;
}

void AtomicFile::commit() {
  if (committed_) return;
  out_.flush();
  const bool written = static_cast<bool>(out_);
  out_.close();
  if (!written || out_.fail()) {
    discard();
    throw io_error(located(path_, 0, "writing " + temp_path_ + " failed (expected a writable disk with free space)"));
  }
  // Make the contents durable before the rename makes them visible.
  const int fd = ::open(temp_path_.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const std::string why = reason();
    if (fd >= 0) ::close(fd);
    discard();
    throw io_error(located(path_, 0, "cannot sync " + temp_path_ + ": " + why + " (expected a writable file)"));
  }
  ::close(fd);
  if (std::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    const std::string why = reason();
    discard();
    throw io_error(located(path_, 0, "cannot rename " + temp_path_ + " onto it: " + why +
                                         " (expected a writable target that is not a directory)"));
  }
  // After the rename: a signal in between unlinks a path that no longer exists (harmless).
  unregister_temporary(registry_slot_);
  registry_slot_ = -1;
  committed_ = true;
}

void write_file_atomically(const std::string& path, const std::string& contents) {
  AtomicFile file(path);
  file.stream().write(contents.data(), static_cast<std::streamsize>(contents.size()));
  file.commit();
}

void check_output_target(const std::string& path, const std::string& flag) {
  if (path.empty()) throw io_error(flag + ": empty output path (expected a file name)");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    throw io_error(located(path, 0, "is a directory (expected a file name for " + flag + ")"));
  const std::size_t slash = path.find_last_of('/');
  const std::string folder = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
  if (::stat(folder.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw io_error(located(path, 0, "folder " + folder + " does not exist (expected an existing folder for " + flag + ")"));
  if (::access(folder.c_str(), W_OK) != 0)
    throw io_error(located(path, 0, "folder " + folder + " is not writable: " + reason() +
                                        " (expected a writable folder for " + flag + ")"));
}

}  // namespace gpis::gp
