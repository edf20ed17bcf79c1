// libFuzzer target: the batch manifest parser (gpis::pipeline::parse_manifest) on arbitrary bytes.
// A parsed manifest must have unique item keys and one item list per object.
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>

#include "gpis/error.h"
#include "gpis/pipeline/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto m = gpis::pipeline::parse_manifest(text, "/batches/fuzz.json");
    std::set<std::string> keys;
    for (const auto& item : m.items) keys.insert(item.key);
    if (keys.size() != m.items.size() || m.object_items.size() != m.objects.size()) __builtin_trap();
  } catch (const gpis::Error&) {
  }
  return 0;
}
