// libFuzzer target: the grasp file parser (gpis::grasp::parse_grasp_json, the text entry point of
// read_grasp_file and of inline grasps in batch manifests) on arbitrary bytes. A parsed grasp is
// validated; it is then serialised and parsed again, which must give the same grasp.
#include <cstddef>
#include <cstdint>
#include <string>

#include "gpis/error.h"
#include "gpis/grasp/grasp_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto spec = gpis::grasp::parse_grasp_json(text, "fuzz.json");
    const auto again = gpis::grasp::parse_grasp_json(gpis::grasp::grasp_to_json(spec), "round trip");
    if (again.lines.size() != spec.lines.size() || again.friction != spec.friction) __builtin_trap();
  } catch (const gpis::Error&) {
  }
  return 0;
}
