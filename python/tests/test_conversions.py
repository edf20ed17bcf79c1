"""dtype and layout conversions: float32, Fortran order, non-contiguous slices, integer arrays and
lists give the same results as the float64 C-order array of the same values."""
import numpy as np
import pytest

import gpis
from conftest import toy_data


@pytest.fixture
def gp_and_queries(toy_gp):
    Q = np.random.default_rng(2).uniform(-2, 2, (30, 2)).astype(np.float32).astype(np.float64)
    return toy_gp, Q


def test_query_layouts(gp_and_queries):
    gp, Q = gp_and_queries
    mean, var = gp.predict(Q)
    assert mean.dtype == np.float64 and mean.flags.c_contiguous and mean.shape == (30,)
    variants = {
        "float32": Q.astype(np.float32),
        "fortran": np.asfortranarray(Q),
        "slice": np.repeat(Q, 2, axis=0)[::2],  # rows with a stride: not contiguous
        "columns": np.hstack([Q, np.zeros((30, 1))])[:, :2],  # a column slice
        "list": Q.tolist(),
    }
    assert not variants["slice"].flags.c_contiguous and not variants["columns"].flags.c_contiguous
    for name, V in variants.items():
        m, v = gp.predict(V)
        np.testing.assert_array_equal(m, mean, err_msg=name)
        np.testing.assert_array_equal(v, var, err_msg=name)
    Qi = np.array([[0, 1], [1, -1]], dtype=np.int64)
    np.testing.assert_array_equal(gp.predict(Qi)[0], gp.predict(Qi.astype(float))[0])


def test_training_layouts():
    X, y = toy_data(n=30, seed=9)
    X = X.astype(np.float32).astype(np.float64)
    y = y.astype(np.float32).astype(np.float64)
    theta = np.log([1.0, 0.7, 0.7])
    ref = gpis.GaussianProcess(X, y, 1e-3, log_params=theta)
    ref.fit()
    Q = np.zeros((3, 2))
    for Xv, yv in [(X.astype(np.float32), y.astype(np.float32)), (np.asfortranarray(X), y),
                   (np.repeat(X, 2, axis=0)[::2], np.repeat(y, 2)[::2])]:  # strided rows
        gp = gpis.GaussianProcess(Xv, yv, 1e-3, log_params=theta)
        gp.fit()
        np.testing.assert_array_equal(gp.predict(Q)[0], ref.predict(Q)[0])
    np.testing.assert_array_equal(ref.X, X)  # the stored data come back as (n, d)


def test_results_are_owned_numpy_arrays(toy_gp):
    mean, var, g, gc = toy_gp.predict(np.zeros((4, 2)), gradient=True)
    for a in (mean, var, g, gc):
        assert isinstance(a, np.ndarray) and a.dtype == np.float64
    del toy_gp
    mean[:] = 1.0  # results outlive the model and are writable
    assert mean.sum() == 4.0
