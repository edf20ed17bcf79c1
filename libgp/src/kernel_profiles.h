#pragma once
// Radial profiles g(s), s = scaled squared distance, for the stationary kernels
// of kernel.h. Each profile gives
//   g, g' = dg/ds, g'' and g''' at one s (scalar route, for derivative blocks), and
//   g and g' on arrays of s (vectorised route, for Gram assembly and LML gradients).
// Where g'' or g''' is singular at s = 0 they are returned as 0 there: every use
// multiplies them by a factor that vanishes faster (d_i d_j or ds/dtheta).
#include <Eigen/Core>
#include <cmath>
#include <limits>

namespace gpis::gp::profiles {

struct Derivatives {
  double g = 0, g1 = 0, g2 = 0, g3 = 0;
};

using Array = Eigen::ArrayXd;

// Squared exponential, eq. 5: g = exp(-s/2).
struct SquaredExponential {
  static constexpr const char* name = "se";
  static constexpr double support = std::numeric_limits<double>::infinity();
  static Derivatives at(double s) {
    const double g = std::exp(-0.5 * s);
    return {g, -0.5 * g, 0.25 * g, -0.125 * g};
  }
  template <class A> static Array value(const A& s) { return (-0.5 * s).exp(); }
  template <class A> static Array slope(const A& s) { return -0.5 * (-0.5 * s).exp(); }
};

// Matern nu = 3/2: g = (1 + c r) exp(-c r), r = sqrt(s), c = sqrt(3).
struct Matern32 {
  static constexpr const char* name = "matern32";
  static constexpr double support = std::numeric_limits<double>::infinity();
  static Derivatives at(double s) {
    const double c = std::sqrt(3.0), r = std::sqrt(s), e = std::exp(-c * r);
    Derivatives d{(1 + c * r) * e, -1.5 * e, 0, 0};
    if (r > 0) {
      d.g2 = 0.75 * c * e / r;
      d.g3 = -0.375 * c * e * (c * r + 1) / (r * r * r);
    }
    return d;
  }
  template <class A> static Array value(const A& s) {
    const Array r = s.sqrt();
    return (1 + std::sqrt(3.0) * r) * (-std::sqrt(3.0) * r).exp();
  }
  template <class A> static Array slope(const A& s) { return -1.5 * (-std::sqrt(3.0) * s.sqrt()).exp(); }
};

// Matern nu = 5/2: g = (1 + c r + c^2 r^2 / 3) exp(-c r), c = sqrt(5).
struct Matern52 {
  static constexpr const char* name = "matern52";
  static constexpr double support = std::numeric_limits<double>::infinity();
  static Derivatives at(double s) {
    const double c = std::sqrt(5.0), r = std::sqrt(s), e = std::exp(-c * r);
    Derivatives d{(1 + c * r + 5.0 * s / 3.0) * e, -(5.0 / 6.0) * (1 + c * r) * e, (25.0 / 12.0) * e, 0};
    if (r > 0) d.g3 = -(25.0 * c / 24.0) * e / r;
    return d;
  }
  template <class A> static Array value(const A& s) {
    const Array r = s.sqrt();
    return (1 + std::sqrt(5.0) * r + (5.0 / 3.0) * s) * (-std::sqrt(5.0) * r).exp();
  }
  template <class A> static Array slope(const A& s) {
    const Array r = s.sqrt();
    return -(5.0 / 6.0) * (1 + std::sqrt(5.0) * r) * (-std::sqrt(5.0) * r).exp();
  }
};

// Thin-plate covariance for implicit surfaces (Williams & Fitzgibbon):
// k = 2 r^3 - 3 R r^2 + R^3, scaled by 1/R^3 so k(0) = sigma_f^2:
// g = 1 - 3 u^2 + 2 u^3 = (1 - u)^2 (1 + 2u), u = r / R < 1, and 0 beyond R.
struct ThinPlate {
  static constexpr const char* name = "thinplate";
  static constexpr double support = 1.0;
  static Derivatives at(double s) {
    if (s >= 1) return {};
    const double u = std::sqrt(s);
    Derivatives d{1 - 3 * s + 2 * s * u, -3 + 3 * u, 0, 0};
    if (u > 0) {
      d.g2 = 1.5 / u;
      d.g3 = -0.75 / (s * u);
    }
    return d;
  }
  template <class A> static Array value(const A& s) {
    const Array u = s.sqrt();
    return (s < 1.0).select(1 - 3 * s + 2 * s * u, 0.0);
  }
  template <class A> static Array slope(const A& s) {
    return (s < 1.0).select(-3 + 3 * s.sqrt(), 0.0);
  }
};

// Wendland phi_{3,1} (C^2, positive definite in up to 3-D): g = (1-u)^4 (4u + 1).
struct Wendland2 {
  static constexpr const char* name = "wendland2";
  static constexpr double support = 1.0;
  static Derivatives at(double s) {
    if (s >= 1) return {};
    const double u = std::sqrt(s), v = 1 - u;
    Derivatives d{v * v * v * v * (4 * u + 1), -10 * v * v * v, 0, 0};
    if (u > 0) {
      d.g2 = 15 * v * v / u;
      d.g3 = -7.5 * (1 - s) / (s * u);
    }
    return d;
  }
  template <class A> static Array value(const A& s) {
    const Array v = (1 - s.sqrt()).max(0.0);
    return v.square().square() * (4 * (1 - v) + 1);
  }
  template <class A> static Array slope(const A& s) {
    const Array v = (1 - s.sqrt()).max(0.0);
    return -10 * v.cube();
  }
};

// Wendland phi_{3,2} (C^4): g = (1-u)^6 (35 u^2 + 18 u + 3) / 3.
struct Wendland4 {
  static constexpr const char* name = "wendland4";
  static constexpr double support = 1.0;
  static Derivatives at(double s) {
    if (s >= 1) return {};
    const double u = std::sqrt(s), v = 1 - u, v2 = v * v, v4 = v2 * v2;
    Derivatives d{v4 * v2 * (35 * s + 18 * u + 3) / 3.0, -(28.0 / 3.0) * v4 * v * (5 * u + 1), 140 * v4, 0};
    if (u > 0) d.g3 = -280 * v2 * v / u;
    return d;
  }
  template <class A> static Array value(const A& s) {
    const Array u = s.sqrt().min(1.0), v = 1 - u, v2 = v.square();
    return v2.cube() * (35 * u.square() + 18 * u + 3) / 3.0;
  }
  template <class A> static Array slope(const A& s) {
    const Array u = s.sqrt().min(1.0), v = 1 - u, v2 = v.square();
    return -(28.0 / 3.0) * v2.square() * v * (5 * u + 1);
  }
};

}  // namespace gpis::gp::profiles
