// Antipodal parallel-jaw candidates on the GPIS mean (see antipodal_sampler.h).
#include "gpis/grasp/antipodal_sampler.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "gpis/error.h"
#include "gpis/grasp/grasp.h"

namespace gpis::grasp {
namespace {

constexpr double kPi = 3.14159265358979323846;


}  // namespace

void mean_and_gradient(const gp::GaussianProcess& gp, const Eigen::MatrixXd& Q, Eigen::VectorXd& mean,
                       Eigen::MatrixXd& gradient) {
  const int d = gp.data().dim;
  const Eigen::Index q = Q.cols();
  const Eigen::VectorXd v = gp.predict_mean(Q, true);  // f(q_0..q_{q-1}), then grad f(q_t) at q + t d + i
  mean = v.head(q);
  gradient = Eigen::Map<const Eigen::MatrixXd>(v.data() + q, d, q);
}

AntipodalResult antipodal_jaw_candidates(const gp::GaussianProcess& gp, const Workspace& workspace,
                                         const Eigen::MatrixXd& surface_points, const AntipodalOptions& o) {
  workspace.validate();
  if (workspace.dim() != 3 || gp.data().dim != 3) throw usage_error("antipodal jaw candidates: 3-D only");
  if (o.count < 1) throw usage_error("antipodal jaw candidates: --candidates must be >= 1");
  if (!std::isfinite(o.max_width) || !(o.max_width > 0.0))
    throw usage_error("antipodal jaw candidates: --jaw-width must be finite and > 0 (got " + std::to_string(o.max_width) + ")");
  if (!std::isfinite(o.friction) || !(o.friction > 0.0))
    throw usage_error("antipodal jaw candidates: friction must be finite and > 0");
  if (!std::isfinite(o.torsion) || o.torsion < 0.0)
    throw usage_error("antipodal jaw candidates: torsion must be finite and >= 0");
  if (o.approach_samples < 1) throw usage_error("antipodal jaw candidates: approach samples must be >= 1");
  if (o.cast_points < 4) throw usage_error("antipodal jaw candidates: cast points must be >= 4");
  if (surface_points.rows() != 3 || surface_points.cols() < 1)
    throw usage_error("antipodal jaw candidates: no surface points (3 x N, N >= 1)");

  const long max_attempts = o.max_attempts > 0 ? o.max_attempts : 20L * o.count;
  const double cos_cone = 1.0 / std::sqrt(1.0 + o.friction * o.friction);  // cos(atan tau)
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<Eigen::Index> pick(0, surface_points.cols() - 1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  AntipodalResult out;
  const int T = o.cast_points;
  // Draws are made in batches so one prediction serves many casts; the batch contents depend on
  // the seed only, and pairs are accepted in draw order, so the result does not depend on it.
  const long batch = 64;
  while (static_cast<int>(out.candidates.size()) < o.count && out.attempts < max_attempts) {
    const long b = std::min(batch, max_attempts - out.attempts);
    Eigen::MatrixXd starts(3, b);
    for (long k = 0; k < b; ++k) starts.col(k) = surface_points.col(pick(rng));
    Eigen::VectorXd mu0;
    Eigen::MatrixXd g0;
    mean_and_gradient(gp, starts, mu0, g0);
    // Newton step onto mu = 0 and the cone axis per draw.
    Eigen::MatrixXd p1(3, b), n1(3, b), axis(3, b);
    std::vector<bool> usable(static_cast<std::size_t>(b), true);
    for (long k = 0; k < b; ++k) {
      const Eigen::Vector3d g = g0.col(k);
      const double g2 = g.squaredNorm();
      // The random numbers are drawn whether or not the draw is usable (seed-only sequence).
      const double angle = 2.0 * kPi * unit(rng), radius = std::sqrt(unit(rng));
      if (!(g2 > 0.0) || !std::isfinite(g2)) {
        usable[static_cast<std::size_t>(k)] = false;
        continue;
      }
      p1.col(k) = starts.col(k) - mu0[k] * g / g2;
      const Eigen::Vector3d n = g / std::sqrt(g2);
      n1.col(k) = n;
      const TangentFrame frame = tangent_frame(n);
      const Eigen::Vector3d v =
          -n + o.friction * radius * (std::cos(angle) * frame.t1 + std::sin(angle) * frame.t2);
      axis.col(k) = v.normalized();
    }
    // Cast every opposite line: T points at s = max_width (j + 1) / T, j = 0..T-1.
    Eigen::MatrixXd cast(3, b * T);
    for (long k = 0; k < b; ++k)
      for (int j = 0; j < T; ++j)
        cast.col(k * T + j) = usable[static_cast<std::size_t>(k)]
                                  ? Eigen::Vector3d(p1.col(k) + o.max_width * (j + 1.0) / T * axis.col(k))
                                  : Eigen::Vector3d(p1.col(k));
    const Eigen::VectorXd mu = gp.predict_mean(cast);
    std::vector<Eigen::Vector3d> p2(static_cast<std::size_t>(b));
    Eigen::MatrixXd p2_matrix(3, b);
    std::vector<int> status(static_cast<std::size_t>(b), 0);  // 0 ok, 1 no crossing/unusable
    for (long k = 0; k < b; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      p2_matrix.col(k) = p1.col(k);
      if (!usable[sk]) {
        status[sk] = 1;
        continue;
      }
      // mu(p1) = 0 after the Newton step: the crossing is the first inside-to-outside change.
      double previous = 0.0, previous_s = 0.0;
      bool inside = false, found = false;
      for (int j = 0; j < T && !found; ++j) {
        const double s = o.max_width * (j + 1.0) / T, m = mu[k * T + j];
        if (m < 0.0) {
          inside = true;
        } else if (inside) {
          const double root = previous_s + (s - previous_s) * (-previous) / (m - previous);
          p2_matrix.col(k) = p1.col(k) + root * axis.col(k);
          found = true;
        }
        previous = m;
        previous_s = s;
      }
      if (!found) status[sk] = 1;
    }
    Eigen::VectorXd mu2;
    Eigen::MatrixXd g2;
    mean_and_gradient(gp, p2_matrix, mu2, g2);
    for (long k = 0; k < b && static_cast<int>(out.candidates.size()) < o.count; ++k) {
      ++out.attempts;
      const auto sk = static_cast<std::size_t>(k);
      if (status[sk] != 0) {
        ++out.no_crossing;
        continue;
      }
      AntipodalPair pair;
      pair.p1 = p1.col(k);
      pair.p2 = p2_matrix.col(k);
      pair.n1 = n1.col(k);
      const double gn = g2.col(k).norm();
      if (!(gn > 0.0)) {
        ++out.no_crossing;
        continue;
      }
      pair.n2 = g2.col(k) / gn;
      pair.width = (pair.p2 - pair.p1).norm();
      if (!(pair.width > 0.0)) {
        ++out.no_crossing;
        continue;
      }
      pair.axis = (pair.p2 - pair.p1) / pair.width;
      if (pair.width > o.max_width) {
        ++out.too_wide;
        continue;
      }
      // Both friction cones contain the axis: at p1 the inward normal is -n1 and the finger
      // pushes along +axis; at p2 the inward normal is -n2 and the finger pushes along -axis.
      if (pair.axis.dot(-pair.n1) < cos_cone || (-pair.axis).dot(-pair.n2) < cos_cone) {
        ++out.outside_cone;
        continue;
      }
      const Eigen::Vector3d centre = 0.5 * (pair.p1 + pair.p2);
      if (!workspace.contains(centre)) {
        ++out.no_crossing;
        continue;
      }
      if (o.min_separation > 0.0) {
        bool duplicate = false;
        for (const auto& kept : out.pairs)
          if ((0.5 * (kept.p1 + kept.p2) - centre).norm() < o.min_separation &&
              std::abs(kept.axis.dot(pair.axis)) > std::cos(o.min_separation)) {
            duplicate = true;
            break;
          }
        if (duplicate) continue;
      }
      for (int a = 0; a < o.approach_samples && static_cast<int>(out.candidates.size()) < o.count; ++a) {
        ParallelJaw jaw;
        jaw.center = centre;
        jaw.axis = pair.axis;
        jaw.width = o.max_width;
        jaw.approach = 2.0 * kPi * unit(rng);
        try {
          out.candidates.push_back(parallel_jaw_grasp(workspace, jaw, o.friction, o.torsion, "antipodal candidate"));
          out.pairs.push_back(pair);
        } catch (const Error&) {
          break;  // a jaw the workspace cannot hold: skipped
        }
      }
    }
  }
  return out;
}

}  // namespace gpis::grasp
