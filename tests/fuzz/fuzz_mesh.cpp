// libFuzzer target: the mesh parsers (OBJ, STL, PLY; byte-buffer entry points
// of gpis::inputs) each on every input; a mesh that parses must validate.
// gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "gpis/error.h"
#include "gpis/inputs/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  using Parser = gpis::inputs::TriangleMesh (*)(std::string_view, const std::string&);
  for (Parser parse : {&gpis::inputs::parse_obj_mesh, &gpis::inputs::parse_stl_mesh, &gpis::inputs::parse_ply_mesh}) {
    try {
      const auto mesh = parse(bytes, "fuzz");
      mesh.validate("fuzz");
    } catch (const gpis::Error&) {
    }
  }
  return 0;
}
