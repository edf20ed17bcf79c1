// libFuzzer target: the model loader (gpis::gp::model_from_json, the text
// entry point load_model_file uses) on arbitrary bytes. Parsing, validation
// and the re-fit all run. gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include "gpis/error.h"
#include "gpis/gp/model_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto loaded = gpis::gp::model_from_json(text, "fuzz.json");
    if (!loaded.gp) __builtin_trap();  // a loaded model is always fitted
  } catch (const gpis::Error&) {
  }
  return 0;
}
