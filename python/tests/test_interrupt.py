"""Ctrl-C (SIGINT, simulated by _thread.interrupt_main) stops a long optimisation, object fit, grasp
evaluation or ranking with KeyboardInterrupt and leaves the model usable (as before the call)."""
import _thread
import signal
import threading
import time

import numpy as np
import pytest

import gpis
from conftest import toy_data


@pytest.fixture(autouse=True)
def python_sigint_handler():
    """Python's own SIGINT handler for the test: a process started with SIGINT ignored (a
    background job of a non-interactive shell, as CI may run us) has none, and then
    _thread.interrupt_main() does nothing. Ctrl-C at a terminal always has it."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def interrupt_after(seconds):
    t = threading.Timer(seconds, _thread.interrupt_main)
    t.start()
    return t


def test_ctrl_c_stops_optimize():
    X, y = toy_data(n=500, seed=1)
    gp = gpis.GaussianProcess(X, y, 1e-3)
    gp.fit()
    before = gp.log_params.copy()
    lml = gp.log_marginal_likelihood()
    # 40 starts x up to 500 evaluations of a 500-point LML: minutes if it were not stopped.
    timer = interrupt_after(0.3)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        gp.optimize(restarts=40, max_evaluations=500, threads=2)
    elapsed = time.perf_counter() - t0
    timer.join()
    print(f"KeyboardInterrupt after {elapsed:.2f} s (signal at 0.3 s)")
    assert elapsed < 10
    np.testing.assert_array_equal(gp.log_params, before)
    assert gp.fitted and gp.log_marginal_likelihood() == lml
    gp.optimize(restarts=0, max_evaluations=5)  # still usable


def test_ctrl_c_stops_rank():
    X, y = toy_data(n=150, seed=2)
    gp = gpis.GaussianProcess(X, y, 1e-4, log_params=np.log([1.0, 0.7, 0.7]))
    gp.fit()
    timer = interrupt_after(0.3)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        gpis.rank(gp, 5000, threads=2, points=20)
    elapsed = time.perf_counter() - t0
    timer.join()
    print(f"KeyboardInterrupt after {elapsed:.2f} s (signal at 0.3 s)")
    assert elapsed < 10
    assert len(gpis.rank(gp, 2, points=20)) == 2


def test_ctrl_c_stops_fit_object():
    # the marker's TSDF view with 200 random starts: tens of seconds if it were not stopped
    timer = interrupt_after(0.5)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        gpis.fit_object("marker", restarts=200, threads=2)
    elapsed = time.perf_counter() - t0
    timer.join()
    print(f"KeyboardInterrupt after {elapsed:.2f} s (signal at 0.5 s)")
    assert elapsed < 10


def test_ctrl_c_stops_evaluate_grasp():
    gp = gpis.fit_object("marker", seed=2)
    spec = gpis.default_grasp(gp, 0.5)
    # 3 x 10^5 joint posterior shapes: minutes if it were not stopped
    timer = interrupt_after(0.5)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        gpis.evaluate_grasp(gp, spec, samples=300000, seed=2)
    elapsed = time.perf_counter() - t0
    timer.join()
    print(f"KeyboardInterrupt after {elapsed:.2f} s (signal at 0.5 s)")
    assert elapsed < 10
    assert gpis.evaluate_grasp(gp, spec, samples=10, seed=2)["expected_quality"] is not None  # still usable


def test_ctrl_c_stops_fit_mid_factorisation():
    # n = 6000: above the size where the dense back end factorises in polled tiles
    # (DenseCholesky::kUntiledCholeskyMax = 4096); one fit is about a second on two cores.
    X, y = toy_data(n=6000, seed=3)
    gp = gpis.GaussianProcess(X, y, 1e-3, solver="dense")
    timer = interrupt_after(0.3)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        gp.fit()
    elapsed = time.perf_counter() - t0
    timer.join()
    print(f"KeyboardInterrupt after {elapsed:.2f} s (signal at 0.3 s)")
    assert not gp.fitted  # the back end stopped before the factor was done
    with pytest.raises(gpis.UsageError, match="not fitted"):
        gp.predict(X[:3])
    assert gp.fit()["termination"] == "SUCCESS"  # still usable
    mean, _ = gp.predict(X[:3])
    assert np.all(np.abs(mean - y[:3]) < 0.1)
