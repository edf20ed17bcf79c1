// Ziggurat standard normals: determinism, moments and the CDF against Phi.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "gpis/grasp/mvn_cdf.h"
#include "gpis/grasp/normal_sampler.h"

using namespace gpis::grasp;

TEST_CASE("normal sampler is deterministic for a seed", "[normal_sampler]") {
  NormalSampler a(7), b(7), c(8);
  std::vector<double> x(1000), y(1000), z(1000);
  a.fill(x.data(), 1000);
  b.fill(y.data(), 1000);
  c.fill(z.data(), 1000);
  CHECK(x == y);
  CHECK(x != z);
}

TEST_CASE("normal sampler matches N(0,1): moments, tails and Kolmogorov distance", "[normal_sampler]") {
  const std::int64_t N = 2000000;
  std::vector<double> x(static_cast<std::size_t>(N));
  NormalSampler s(12345);
  s.fill(x.data(), N);
  double m1 = 0, m2 = 0, m3 = 0, m4 = 0;
  std::int64_t beyond3 = 0, beyond_r = 0;
  for (double v : x) {
    m1 += v;
    m2 += v * v;
    m3 += v * v * v;
    m4 += v * v * v * v;
    if (std::abs(v) > 3.0) ++beyond3;
    if (std::abs(v) > 3.442619855899) ++beyond_r;  // the ziggurat's tail region
  }
  const double n = static_cast<double>(N);
  m1 /= n, m2 /= n, m3 /= n, m4 /= n;
  // Standard errors of the sample moments: sqrt(Var(X^k) / N), Var = E X^{2k} - (E X^k)^2:
  // k=1: 1, k=2: 2, k=3: 15, k=4: 96. Allow 5 standard errors.
  CHECK(std::abs(m1) <= 5.0 * std::sqrt(1.0 / n));
  CHECK(std::abs(m2 - 1.0) <= 5.0 * std::sqrt(2.0 / n));
  CHECK(std::abs(m3) <= 5.0 * std::sqrt(15.0 / n));
  CHECK(std::abs(m4 - 3.0) <= 5.0 * std::sqrt(96.0 / n));
  // Tail counts are binomial: p = 2 Phi(-a); 5 standard errors.
  for (auto [count, a] : {std::pair<std::int64_t, double>{beyond3, 3.0}, {beyond_r, 3.442619855899}}) {
    const double p = 2.0 * normal_cdf(-a);
    CHECK(std::abs(static_cast<double>(count) / n - p) <= 5.0 * std::sqrt(p * (1 - p) / n));
  }
  // Kolmogorov-Smirnov: sqrt(N) D_N exceeds 1.95 with probability ~0.001.
  std::sort(x.begin(), x.end());
  double D = 0.0;
  for (std::int64_t i = 0; i < N; ++i) {
    const double F = normal_cdf(x[static_cast<std::size_t>(i)]);
    D = std::max({D, F - static_cast<double>(i) / n, static_cast<double>(i + 1) / n - F});
  }
  CHECK(std::sqrt(n) * D < 1.95);
}
