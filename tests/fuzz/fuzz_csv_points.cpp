// libFuzzer target: gpis::gp::read_points_csv (2-D and 3-D) on arbitrary bytes.
// gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>

#include "fuzz_input_file.h"
#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = gpis::fuzz::write_input(data, size, ".csv");
  for (int dim : {2, 3}) {
    try {
      const auto points = gpis::gp::read_points_csv(path, dim);
      if (points.rows() != dim || !points.allFinite()) __builtin_trap();  // the reader's contract
    } catch (const gpis::Error&) {
    }
  }
  return 0;
}
