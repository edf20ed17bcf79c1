#include "gpis/grasp/normal_sampler.h"

#include <cmath>

namespace gpis::grasp {

namespace {
constexpr double kR = 3.442619855899;           // start of the tail (128 layers)
constexpr double kV = 9.91256303526217e-3;      // area of each layer
constexpr double kM1 = 2147483648.0;            // 2^31
}  // namespace

NormalSampler::NormalSampler(std::uint64_t seed) : rng_(seed) {
  double dn = kR, tn = dn;
  const double q = kV / std::exp(-0.5 * dn * dn);
  kn_[0] = static_cast<std::uint32_t>((dn / q) * kM1);
  kn_[1] = 0;
  wn_[0] = q / kM1;
  wn_[127] = dn / kM1;
  fn_[0] = 1.0;
  fn_[127] = std::exp(-0.5 * dn * dn);
  for (int i = 126; i >= 1; --i) {
    dn = std::sqrt(-2.0 * std::log(kV / dn + std::exp(-0.5 * dn * dn)));
    kn_[i + 1] = static_cast<std::uint32_t>((dn / tn) * kM1);
    tn = dn;
    fn_[i] = std::exp(-0.5 * dn * dn);
    wn_[i] = dn / kM1;
  }
}

double NormalSampler::uniform_open() {
  return (static_cast<double>(rng_() >> 11) + 1.0) * (1.0 / 9007199254740992.0);
}

double NormalSampler::slow_path(std::int32_t hz, int layer) {
  for (;;) {
    const double x = static_cast<double>(hz) * wn_[layer];
    if (layer == 0) {  // the tail beyond kR (Marsaglia's exponential rejection)
      double xt, y;
      do {
        xt = -std::log(uniform_open()) / kR;
        y = -std::log(uniform_open());
      } while (y + y < xt * xt);
      return hz > 0 ? kR + xt : -kR - xt;
    }
    // The wedge between layers: accept under the density.
    if (fn_[layer] + uniform_open() * (fn_[layer - 1] - fn_[layer]) < std::exp(-0.5 * x * x)) return x;
    const std::uint32_t w = next_word();
    layer = static_cast<int>(w & 127u);
    hz = static_cast<std::int32_t>(w & ~127u);
    const std::uint32_t magnitude =
        hz < 0 ? 0u - static_cast<std::uint32_t>(hz) : static_cast<std::uint32_t>(hz);
    if (magnitude < kn_[layer]) return static_cast<double>(hz) * wn_[layer];
  }
}

}  // namespace gpis::grasp
