// libFuzzer target: gpis::gp::read_training_csv on arbitrary bytes, with the
// CLI's default options and with fixed noise + normals as gradients.
// gpis::Error is the documented outcome for bad input; anything else (another
// exception, a sanitizer report, an abort) is a bug.
#include <cstddef>
#include <cstdint>

#include "fuzz_input_file.h"
#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = gpis::fuzz::write_input(data, size, ".csv");
  try {
    const auto training = gpis::gp::read_training_csv(path);
    training.validate();
  } catch (const gpis::Error&) {
  }
  try {
    gpis::gp::CsvOptions options;
    options.noise_meaning = gpis::gp::CsvOptions::NoiseMeaning::StandardDeviation;
    options.fixed_noise_std = 0.1;
    options.normals = gpis::gp::CsvOptions::Normals::Gradients;
    const auto training = gpis::gp::read_training_csv(path, options);
    training.validate();
  } catch (const gpis::Error&) {
  }
  return 0;
}
