"""The posterior equals scikit-learn's GaussianProcessRegressor at fixed hyperparameters: an
independent implementation of eqs. 3-4 (and of the log marginal likelihood)."""
import numpy as np
import pytest

import gpis
from conftest import toy_data

sk = pytest.importorskip("sklearn.gaussian_process")
kernels = pytest.importorskip("sklearn.gaussian_process.kernels")


@pytest.mark.parametrize("kernel,sk_kernel", [
    ("se", lambda l: kernels.RBF(length_scale=l)),
    ("matern32", lambda l: kernels.Matern(length_scale=l, nu=1.5)),
    ("matern52", lambda l: kernels.Matern(length_scale=l, nu=2.5)),
])
def test_mean_and_variance_equal_sklearn(kernel, sk_kernel):
    X, y = toy_data(n=80, seed=3)
    noise = np.random.default_rng(4).uniform(1e-3, 1e-2, len(y))  # per-point variances (sklearn's alpha)
    sf, ls = 1.3, np.array([0.6, 0.9])
    gp = gpis.GaussianProcess(X, y, noise, kernel=kernel, ard=True, prior_mean="zero",
                              log_params=np.log(np.r_[sf, ls]))
    gp.fit()
    ref = sk.GaussianProcessRegressor(kernels.ConstantKernel(sf ** 2, "fixed") * sk_kernel(ls), alpha=noise,
                                      optimizer=None, normalize_y=False).fit(X, y)
    Q = np.random.default_rng(5).uniform(-2.5, 2.5, size=(200, 2))
    mean, var = gp.predict(Q)
    ref_mean, ref_std = ref.predict(Q, return_std=True)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-9, atol=0)
    np.testing.assert_allclose(var, ref_std ** 2, rtol=1e-9, atol=0)
    assert gp.log_marginal_likelihood() == pytest.approx(ref.log_marginal_likelihood_value_, rel=1e-9)


def test_constant_prior_mean_is_sklearn_on_shifted_values():
    X, y = toy_data(n=50, seed=6)
    gp = gpis.GaussianProcess(X, y, 1e-3, prior_mean=0.5, log_params=np.log([1.0, 0.8, 0.8]))
    gp.fit()
    ref = sk.GaussianProcessRegressor(kernels.ConstantKernel(1.0, "fixed") * kernels.RBF([0.8, 0.8]), alpha=1e-3,
                                      optimizer=None).fit(X, y - 0.5)
    Q = np.random.default_rng(7).uniform(-2, 2, size=(50, 2))
    np.testing.assert_allclose(gp.predict(Q)[0], ref.predict(Q) + 0.5, rtol=1e-9)
