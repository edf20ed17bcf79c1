// Whole-file reads (gpis/gp/read_file.h): the bytes exactly, and one-line Input errors naming the
// path and what the file was meant to be.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <string>

#include "gpis/error.h"
#include "gpis/gp/read_file.h"

namespace fs = std::filesystem;
using gpis::gp::read_file;

namespace {
gpis::Error error_of(const std::string& path, const std::string& what) {
  try {
    read_file(path, what);
  } catch (const gpis::Error& e) {
    return e;
  }
  FAIL("no error for " << path);
  return gpis::Error(gpis::ErrorCategory::Usage, "");
}
}  // namespace

TEST_CASE("read_file returns every byte and names the path when it cannot read", "[read_file]") {
  const fs::path dir = fs::temp_directory_path() / ("gpis_test_read_file_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "bytes.bin";
  const std::string bytes("a\0b\r\n\xff\x00z", 8);  // NULs, CR LF and a high byte survive
  std::ofstream(file, std::ios::binary) << bytes;
  CHECK(read_file(file.string()) == bytes);
  std::ofstream(dir / "empty.txt", std::ios::binary).flush();
  CHECK(read_file((dir / "empty.txt").string()).empty());

  const gpis::Error missing = error_of((dir / "missing.json").string(), "grasp file");
  CHECK(missing.category() == gpis::ErrorCategory::Input);
  CHECK(std::string(missing.what()) ==
        (dir / "missing.json").string() + ": cannot open the grasp file: No such file or directory (expected a readable grasp file)");
  const gpis::Error folder = error_of(dir.string(), "manifest");
  CHECK(folder.category() == gpis::ErrorCategory::Input);
  CHECK(std::string(folder.what()) == dir.string() + ": cannot open the manifest: is a directory (expected a readable manifest)");
  fs::remove_all(dir);
}
