"""1000 repeated calls leak neither references nor memory."""
import gc
import sys
import tracemalloc

import numpy as np
import pytest

import gpis


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def calls(gp, Q, C, N, z):
    gp.predict(Q, gradient=True)
    gp.joint(Q[:5])
    gp.log_marginal_likelihood(gradient=True)
    gpis.ferrari_canny(C, N, z, 0.5)
    try:
        gp.predict(np.zeros((2, 3)))
    except gpis.UsageError:
        pass
    small = gpis.GaussianProcess(Q[:10], np.zeros(10), 0.1)
    small.fit()
    _ = small.log_params, small.param_names


def test_no_leak_over_1000_calls(toy_gp):
    Q = np.random.default_rng(0).uniform(-2, 2, (100, 2))
    C, N, z = np.array([[-1.0, 0], [1, 0]]), np.array([[1.0, 0], [-1, 0]]), np.zeros(2)
    inputs = (Q, C, N, z)
    for _ in range(50):  # warm up caches and allocator pools
        calls(toy_gp, *inputs)
    gc.collect()
    refs = [sys.getrefcount(a) for a in inputs]
    tracemalloc.start()
    rss0 = rss_bytes()
    snap0 = tracemalloc.take_snapshot()
    for _ in range(1000):
        calls(toy_gp, *inputs)
    gc.collect()
    snap1 = tracemalloc.take_snapshot()
    rss1 = rss_bytes()
    tracemalloc.stop()
    assert [sys.getrefcount(a) for a in inputs] == refs
    python_growth = sum(s.size_diff for s in snap1.compare_to(snap0, "filename"))
    print(f"python heap {python_growth} B, RSS {rss1 - rss0} B over 1000 rounds")
    # A round returns ~9 kB of numpy data owned by C++ (capsules; not seen by tracemalloc: the predict
    # outputs alone are 6.4 kB) and ~1 kB of Python objects (dicts, tuples): leaking either over 1000
    # rounds would exceed these bounds (measured: 0 B RSS, < 1 kB Python heap).
    assert python_growth < 200_000
    assert rss1 - rss0 < 1_000_000
