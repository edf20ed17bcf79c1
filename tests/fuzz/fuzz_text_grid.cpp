// libFuzzer target: gpis::inputs::read_text_grid on arbitrary bytes; a grid
// that loads must validate and convert to a training set.
// gpis::Error is expected; anything else is a bug.
#include <cstddef>
#include <cstdint>

#include "fuzz_input_file.h"
#include "gpis/error.h"
#include "gpis/inputs/grid_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = gpis::fuzz::write_input(data, size, ".grid");
  try {
    const auto grid = gpis::inputs::read_text_grid(path);
    grid.validate(path);
    gpis::inputs::GridTrainingOptions options;
    options.truncation = 1.0;
    options.thin_truncated_stride = 2;
    const auto training = gpis::inputs::grid_to_training(grid, options);
    training.validate();
  } catch (const gpis::Error&) {
  }
  return 0;
}
