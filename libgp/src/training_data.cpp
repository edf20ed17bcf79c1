#include "gpis/gp/training_data.h"

#include <cmath>

#include "gpis/error.h"

namespace gpis::gp {

Eigen::VectorXd TrainingData::observation_vector() const {
  Eigen::VectorXd v(num_observations());
  v.head(num_values()) = y;
  for (Eigen::Index a = 0; a < num_gradients(); ++a) v.segment(num_values() + a * dim, dim) = grad.col(a);
  return v;
}

void TrainingData::validate(const std::string& source) const {
  auto fail = [&](const std::string& what) { throw input_error(source + ": " + what); };
  if (dim < 1 || dim > 3) fail("dimension must be 1, 2 or 3 (got " + std::to_string(dim) + ")");
  if (X.rows() != dim) fail("value inputs have " + std::to_string(X.rows()) + " coordinates, expected " + std::to_string(dim));
  if (X.cols() == 0) fail("no value observations (a GPIS needs at least one)");
  if (y.size() != X.cols()) fail("number of values does not match number of points");
  if (noise_var.size() != X.cols()) fail("number of noise entries does not match number of points");
  if (!X.allFinite()) fail("a coordinate is not finite");
  if (!y.allFinite()) fail("a value is not finite");
  for (Eigen::Index i = 0; i < noise_var.size(); ++i)
    if (!(noise_var[i] > 0) || !std::isfinite(noise_var[i]))
      fail("noise of point " + std::to_string(i + 1) + " is " + std::to_string(noise_var[i]) + " (expected > 0)");
  if (grad_X.cols() > 0 || grad.cols() > 0) {
    if (grad_X.rows() != dim || grad.rows() != dim || grad.cols() != grad_X.cols())
      fail("gradient observations have inconsistent sizes");
    if (grad_noise_var.size() != grad_X.cols()) fail("number of gradient noise entries does not match");
    if (!grad_X.allFinite() || !grad.allFinite()) fail("a gradient observation is not finite");
    if (!(grad_noise_var.array() > 0).all() || !grad_noise_var.allFinite()) fail("gradient noise must be > 0");
  }
}

}  // namespace gpis::gp
