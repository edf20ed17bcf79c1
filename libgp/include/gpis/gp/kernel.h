#pragma once
// Covariance functions for GPIS (paper Sec. III.B).
//
// Every kernel here is stationary and radial in a scaled distance:
//   k(x, y) = sigma_f^2 * g(s),   s = sum_i (x_i - y_i)^2 / l_i^2,
// with one length scale per dimension (ARD) or one shared. The profile g and
// its derivatives in s give every quantity the GP needs:
//   dk/dx_i        =  2 sigma_f^2 g'(s) d_i / l_i^2                  (d = x - y)
//   d2k/dx_i dy_j  = -sigma_f^2 [4 g''(s) d_i d_j / (l_i^2 l_j^2) + 2 g'(s) delta_ij / l_i^2]
// which are the covariance identities under eq. 4 (Solak et al.).
//
// Hyperparameters live in log space: theta = [log sigma_f, log l_1, ..., log l_L],
// each with a lower and an upper bound.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace gpis::gp {

// Points are stored as the columns of a dim x n matrix.
using Points = Eigen::MatrixXd;

class Kernel {
 public:
  virtual ~Kernel() = default;

  // "se", "matern32", "matern52", "thinplate", "wendland2", "wendland4".
  // ard = true gives one length scale per dimension; false one shared scale.
  // Throws gpis::Error (Usage) on an unknown name or a dim outside {1, 2, 3}.
  static std::unique_ptr<Kernel> Create(const std::string& name, int dim, bool ard);
  static std::unique_ptr<Kernel> Create(const std::string& name, int dim);  // default ARD choice
  static std::vector<std::string> Names();

  virtual std::unique_ptr<Kernel> clone() const = 0;
  virtual std::string name() const = 0;
  int dim() const { return dim_; }
  bool ard() const { return num_params() > 2; }

  // ---- hyperparameters (log space)
  int num_params() const { return static_cast<int>(log_params_.size()); }
  const Eigen::VectorXd& log_params() const { return log_params_; }
  void set_log_params(const Eigen::VectorXd& theta);  // throws if size or finiteness is wrong
  const Eigen::VectorXd& lower_bounds() const { return lower_; }
  const Eigen::VectorXd& upper_bounds() const { return upper_; }
  void set_bounds(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);  // throws if lower >= upper
  std::vector<std::string> param_names() const;
  double signal_variance() const;          // sigma_f^2
  double length_scale(int i) const;        // l_i (the shared one when not ARD)
  // Distance beyond which k = 0 in the scaled metric (1 for compact profiles), or +inf.
  virtual double scaled_support() const = 0;
  // Largest input-space distance with k != 0 (max_i l_i * scaled_support()).
  double support_radius() const;

  // ---- evaluation at one pair of points (x, y of length dim)
  virtual double value(const double* x, const double* y) const = 0;
  // (dim+1) x (dim+1) block: B(0,0) = k, B(i+1,0) = dk/dx_i, B(0,j+1) = dk/dy_j,
  // B(i+1,j+1) = d2k/dx_i dy_j.
  virtual void block(const double* x, const double* y, Eigen::Ref<Eigen::MatrixXd> B) const = 0;
  // d k(x,y) / d theta_p for every p (length num_params()).
  virtual void value_param_gradient(const double* x, const double* y, double* dk) const = 0;
  // d B / d theta_p for one p, same layout as block().
  virtual void block_param_gradient(const double* x, const double* y, int p,
                                    Eigen::Ref<Eigen::MatrixXd> dB) const = 0;

  // ---- batched, vectorised and multi-threaded value assembly
  // K(i, j) = k(X.col(i), Y.col(j)).
  virtual void gram(const Points& X, const Points& Y, Eigen::MatrixXd& K) const = 0;
  // Symmetric K(X, X); fills the lower triangle, and the upper too when full = true.
  virtual void gram_symmetric(const Points& X, Eigen::MatrixXd& K, bool full) const = 0;
  // Sum over the lower triangle (i >= j, diagonal once, off-diagonal twice) of
  // W(i,j) * dk(x_i, x_j)/dtheta_p, for every p: what every LML gradient needs
  // (tr(W dK/dtheta) for symmetric W) without forming dK.
  virtual Eigen::VectorXd contract_param_gradient(const Points& X, const Eigen::MatrixXd& W) const = 0;

 protected:
  Kernel(int dim, int num_length_scales);
  int dim_;
  Eigen::VectorXd log_params_, lower_, upper_;
};

}  // namespace gpis::gp
