"""Two Python threads fitting two dense models at once (n = 1500, 3-D), with one BLAS and one
OpenMP thread per call, so that the fits can only overlap by running in parallel. Prints JSON:
  one      best of 3 wall times of one thread's 3 fits (s)
  two      best of 3 wall times of two threads' 3 fits each, started together (s)
  ratio    two / one (the GIL held throughout would give ~2; issue 18 asks < 1.6 on two free cores)
  overlap  share of the last two-thread run in which both threads were inside fit() at once, from
           the C++ side's steady-clock intervals (GaussianProcess._fit_interval_in_cpp); 0 if the
           GIL were held during fit(), however loaded the machine
  load     the 1-minute load average at the end
Run it in a fresh interpreter with OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 (bench_gil.py and
python/tests/test_gil.py do). Usage: PYTHONPATH=build/python /usr/bin/python3 python/bench/gil_overlap.py"""
import json
import os
import threading
import time

import numpy as np

import gpis


def model(seed):
    X = np.random.default_rng(seed).uniform(-2, 2, (1500, 3))
    y = np.linalg.norm(X, axis=1) - 1
    return gpis.GaussianProcess(X, y, 1e-2, solver="dense", log_params=np.log([1.0, 0.5, 0.5, 0.5]))


def main():
    a, b = model(1), model(2)
    intervals = {}

    def work(gp, key):
        intervals[key] = [gp._fit_interval_in_cpp() for _ in range(3)]

    def timed(models):
        threads = [threading.Thread(target=work, args=(m, i)) for i, m in enumerate(models)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        return time.perf_counter() - t0

    work(a, 0)  # warm up
    work(b, 1)
    one = min(timed([a]) for _ in range(3))
    two = min(timed([a, b]) for _ in range(3))
    inside = [sum(t1 - t0 for t0, t1 in intervals[k]) for k in (0, 1)]
    both = sum(max(0.0, min(a1, b1) - max(a0, b0)) for a0, a1 in intervals[0] for b0, b1 in intervals[1])
    print(json.dumps({"one": one, "two": two, "ratio": two / one, "overlap": both / min(inside),
                      "load": os.getloadavg()[0]}))


if __name__ == "__main__":
    main()
