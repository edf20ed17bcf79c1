"""Long calls release the GIL, so two Python threads fit two models at once.

Two checks, in a subprocess with one BLAS and one OpenMP thread per call (so that the two fits
can only overlap by running in parallel), on a problem large enough for the thread start-up to
vanish (n = 1500, dense):
  - the fits of the two threads overlap in time, measured inside C++ (steady clock): while the
    GIL is held during a call, another thread cannot even enter one, so the overlap would be 0.
    This holds however loaded the machine is;
  - two threads fitting at once take less than 1.6x the time of one thread (the issue's check;
    with the GIL held it would be ~2x). It needs two free cores, so it is asserted only when the
    machine is quiet (1-minute load average < 1.5); otherwise it is printed.
"""
import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import threading, time
    import numpy as np
    import gpis
    def model(seed):
        X = np.random.default_rng(seed).uniform(-2, 2, (1500, 3))
        y = np.linalg.norm(X, axis=1) - 1
        return gpis.GaussianProcess(X, y, 1e-2, solver="dense", log_params=np.log([1.0, 0.5, 0.5, 0.5]))
    a, b = model(1), model(2)
    intervals = {}
    def work(gp, key):
        intervals[key] = [gp._fit_interval_in_cpp() for _ in range(3)]
    def timed(models):
        t = [threading.Thread(target=work, args=(m, i)) for i, m in enumerate(models)]
        t0 = time.perf_counter()
        for x in t: x.start()
        for x in t: x.join()
        return time.perf_counter() - t0
    work(a, 0); work(b, 1)  # warm up
    one = min(timed([a]) for _ in range(3))
    two = min(timed([a, b]) for _ in range(3))
    # overlap of the last two-thread run: the time both threads were inside fit() at once
    inside = [sum(t1 - t0 for t0, t1 in intervals[k]) for k in (0, 1)]
    both = 0.0
    for a0, a1 in intervals[0]:
        for b0, b1 in intervals[1]:
            both += max(0.0, min(a1, b1) - max(a0, b0))
    print(one, two, both / min(inside))
""")


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs 2 cores")
def test_two_threads_fit_in_parallel():
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    one, two, overlap = map(float, out.stdout.split())
    load = os.getloadavg()[0]
    print(f"one thread {one:.3f} s, two threads {two:.3f} s, ratio {two / one:.2f}; fits overlapping "
          f"{100 * overlap:.0f}% of the time; load average {load:.1f}")
    assert overlap > 0.5
    if load < 1.5:
        assert two < 1.6 * one
