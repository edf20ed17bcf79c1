// libFuzzer target: reading an existing batch results file for a restart (gpis::pipeline::ResultLog
// on arbitrary bytes, against a fixed manifest): recovery of finished items, truncation of a
// partial last line, and the final sort. gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_input_file.h"
#include "gpis/error.h"
#include "gpis/pipeline/result_log.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto manifest = gpis::pipeline::parse_manifest(
      R"({"objects": ["circle", "marker"], "grasps": ["default", {"candidates": 3}]})", "fuzz_manifest.json");
  const std::string path = gpis::fuzz::write_input(data, size, ".jsonl");
  try {
    gpis::pipeline::ResultLog log(path, manifest, false);
    if (log.recovered() > manifest.items.size()) __builtin_trap();
    if (log.finalize() != log.recovered()) __builtin_trap();  // every whole line was one finished item
  } catch (const gpis::Error&) {
  }
  return 0;
}
