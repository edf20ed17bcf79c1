// libFuzzer target: gpis::inputs::read_npy_grid on arbitrary bytes; a grid
// that loads must validate. gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>

#include "fuzz_input_file.h"
#include "gpis/error.h"
#include "gpis/inputs/grid_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = gpis::fuzz::write_input(data, size, ".npy");
  try {
    const auto grid = gpis::inputs::read_npy_grid(path);
    grid.validate(path);
  } catch (const gpis::Error&) {
  }
  return 0;
}
