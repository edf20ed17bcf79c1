// libFuzzer target: the point-cloud parsers (PLY, PCD, XYZ; byte-buffer entry
// points of gpis::inputs) each on every input; a cloud that parses must
// validate. gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "gpis/error.h"
#include "gpis/inputs/point_cloud.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  using Parser = gpis::inputs::PointCloud (*)(std::string_view, const std::string&);
  for (Parser parse : {&gpis::inputs::parse_ply_cloud, &gpis::inputs::parse_pcd_cloud, &gpis::inputs::parse_xyz_cloud}) {
    try {
      const auto cloud = parse(bytes, "fuzz");
      cloud.validate("fuzz");
    } catch (const gpis::Error&) {
    }
  }
  return 0;
}
