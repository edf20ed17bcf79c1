"""Shared fixtures of the gpis Python tests. scripts/test.sh runs them with
PYTHONPATH=<build>/python (the built package) and GPIS_EXE=<build>/apps/gpis (the CLI)."""
import os
import pathlib

import numpy as np
import pytest

import gpis


def gpis_exe():
    """The `gpis` CLI of the same build: $GPIS_EXE, else <build>/apps/gpis next to the package."""
    exe = os.environ.get("GPIS_EXE")
    if not exe:
        exe = str(pathlib.Path(gpis.__file__).resolve().parents[2] / "apps" / "gpis")
    return exe


@pytest.fixture(scope="session")
def cli():
    exe = gpis_exe()
    if not os.path.exists(exe):
        pytest.skip("the gpis CLI is not built (set GPIS_EXE)")
    return exe


def toy_data(n=60, seed=0, dim=2):
    """Noisy signed distances to a circle of radius 1 in [-2, 2]^dim."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, dim))
    y = np.linalg.norm(X, axis=1) - 1.0 + rng.normal(0, 0.01, n)
    return X, y


@pytest.fixture
def toy_gp():
    X, y = toy_data()
    gp = gpis.GaussianProcess(X, y, 1e-4, prior_mean="zero", log_params=np.log([1.0, 0.7, 0.7]))
    gp.fit()
    return gp


def plain(x):
    """numpy arrays to lists and NaN to None, as the CLI's JSON has them."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, float) and (x != x or x in (float("inf"), float("-inf"))):
        return None  # nlohmann::json writes NaN and infinities as null
    return x
