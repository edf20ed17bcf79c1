#pragma once
// Observations of a signed-distance function: f = 0 on the surface, f > 0
// outside, f < 0 inside. Values carry per-point noise (eq. 1 with a sigma_i per
// point); gradient (surface-normal) observations are optional.
#include <Eigen/Core>
#include <string>

namespace gpis::gp {

struct TrainingData {
  int dim = 2;
  Eigen::MatrixXd X;            // dim x n   value-observation inputs
  Eigen::VectorXd y;            // n         observed f
  Eigen::VectorXd noise_var;    // n         sigma_i^2 of each value (> 0)
  Eigen::MatrixXd grad_X;       // dim x m   gradient-observation inputs (m may be 0)
  Eigen::MatrixXd grad;         // dim x m   observed gradient of f
  Eigen::VectorXd grad_noise_var;  // m      variance of each gradient component (> 0)

  Eigen::Index num_values() const { return X.cols(); }
  Eigen::Index num_gradients() const { return grad_X.cols(); }
  // Length of the observation vector: values first, then gradients point by point.
  Eigen::Index num_observations() const { return X.cols() + dim * grad_X.cols(); }
  // [y; grad(:,0); grad(:,1); ...]
  Eigen::VectorXd observation_vector() const;
  // Throws gpis::Error (Input) naming `source` when sizes disagree, a value is
  // not finite, a noise is not positive, or there are no observations.
  void validate(const std::string& source = "training data") const;
};

}  // namespace gpis::gp
