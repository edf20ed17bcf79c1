#pragma once
// Fast, platform-independent standard normal draws for the Monte Carlo
// validation (issue 5, item 7: 10^5 joint samples along a T = 100 line in
// <= 1 s). Marsaglia & Tsang's ziggurat (J. Stat. Software 5(8), 2000) with 128
// layers, driven by std::mt19937_64: the layer index and the 32-bit signed
// abscissa come from disjoint bits of one 64-bit output, so they are
// independent. Same seed, same stream on every platform (the tables are built
// from exp/log/sqrt in double precision at construction).
#include <cstdint>
#include <random>

namespace gpis::grasp {

class NormalSampler {
 public:
  explicit NormalSampler(std::uint64_t seed);
  double operator()() {
    const std::uint32_t w = next_word();
    const auto layer = static_cast<int>(w & 127u);
    const auto hz = static_cast<std::int32_t>(w & ~127u);
    const std::uint32_t magnitude = hz < 0 ? 0u - static_cast<std::uint32_t>(hz) : static_cast<std::uint32_t>(hz);
    if (magnitude < kn_[layer]) return static_cast<double>(hz) * wn_[layer];  // ~99% of draws
    return slow_path(hz, layer);
  }
  // Fills n doubles.
  void fill(double* out, std::int64_t n) {
    for (std::int64_t i = 0; i < n; ++i) out[i] = (*this)();
  }
  std::mt19937_64& engine() { return rng_; }

 private:
  // Two 32-bit words per engine output (halves the cost of the engine).
  std::uint32_t next_word() {
    if (have_word_) {
      have_word_ = false;
      return spare_word_;
    }
    const std::uint64_t u = rng_();
    spare_word_ = static_cast<std::uint32_t>(u >> 32);
    have_word_ = true;
    return static_cast<std::uint32_t>(u);
  }
  double slow_path(std::int32_t hz, int layer);
  double uniform_open();  // (0, 1]
  std::mt19937_64 rng_;
  std::uint32_t spare_word_ = 0;
  bool have_word_ = false;
  std::uint32_t kn_[128];
  double wn_[128], fn_[128];
};

}  // namespace gpis::grasp
