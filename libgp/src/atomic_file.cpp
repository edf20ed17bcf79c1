// Write-then-rename output files (see atomic_file.h).
#include "gpis/gp/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "gpis/error.h"

namespace gpis::gp {
namespace {
std::string reason() { return std::strerror(errno); }
}  // namespace

AtomicFile::AtomicFile(std::string path)
    : path_(std::move(path)), temp_path_(path_ + ".tmp." + std::to_string(::getpid())) {
  if (path_.empty()) throw io_error("empty output path (expected a file name)");
  errno = 0;
  out_.open(temp_path_, std::ios::binary | std::ios::trunc);
  if (!out_) {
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
  committed_ = true;
}

void write_file_atomically(const std::string& path, const std::string& contents) {
  AtomicFile file(path);
  file.stream().write(contents.data(), static_cast<std::streamsize>(contents.size()));
  file.commit();
}

}  // namespace gpis::gp
