#pragma once
// Helpers shared by the libFuzzer targets: the readers take a path, so each
// input is written to one scratch file per process (tmpfs when there is one)
// and read back through the public API, exactly as the CLI reads it.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace gpis::fuzz {

inline std::string scratch_path(const char* suffix) {
  const char* dir = std::getenv("GPIS_FUZZ_TMPDIR");
  std::string base = dir != nullptr ? dir : (::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp");
  return base + "/gpis_fuzz_" + std::to_string(::getpid()) + suffix;
}

// Writes the input to the scratch file and returns its path.
inline std::string write_input(const std::uint8_t* data, std::size_t size, const char* suffix) {
  static const std::string path = scratch_path(suffix);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();  // the harness, not the reader, is broken
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace gpis::fuzz
