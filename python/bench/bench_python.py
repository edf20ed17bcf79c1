"""Overhead of the gpis Python module against the same C++ calls (issue 18, "Must reach"):
  - a dense fit at n = 4000 (3-D, SE): gp.fit() timed in Python against the same fit() timed in
    C++ inside the module (GaussianProcess._fit_seconds_in_cpp), medians of 3 each;
  - Ferrari-Canny per call: N calls of gpis.ferrari_canny from a Python loop against N calls of
    grasp::ferrari_canny in a C++ loop (_ferrari_canny_seconds_in_cpp), 2-D and 3-D grasps;
  - `import gpis` in a fresh interpreter (median of 5), alone and after numpy.
Prints JSON. Usage: PYTHONPATH=build/python /usr/bin/python3 python/bench/bench_python.py [n]"""
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import gpis


def median_of(k, f):
    return statistics.median(f() for _ in range(k))


def import_seconds(pre=""):
    code = f"{pre}import time; t = time.perf_counter(); import gpis; print(time.perf_counter() - t)"
    return median_of(5, lambda: float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                                      check=True, env=os.environ).stdout))


def dense_fit(n):
    rng = np.random.default_rng(7)
    X = rng.uniform(-1, 1, (n, 3))
    y = np.linalg.norm(X, axis=1) - 0.5 + rng.normal(0, 0.01, n)
    gp = gpis.GaussianProcess(X, y, 1e-4, solver="dense", log_params=np.log([1.0, 0.3, 0.3, 0.3]))
    gp.fit()  # warm up (allocations, BLAS threads)

    def py():
        t = time.perf_counter()
        gp.fit()
        return time.perf_counter() - t

    py_s = median_of(3, py)
    cpp_s = median_of(3, gp._fit_seconds_in_cpp)
    return {"n": n, "dim": 3, "python_s": py_s, "cpp_s": cpp_s, "overhead_percent": 100 * (py_s - cpp_s) / cpp_s}


def ferrari_canny(dim, calls=20000):
    if dim == 2:
        C, N, z = np.array([[-1.0, 0.1], [1, -0.1]]), np.array([[1.0, 0], [-1, 0]]), np.zeros(2)
    else:
        C = np.array([[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]])
        N = -C
        z = np.array([0.05, 0.02, 0.01])
    gpis.ferrari_canny(C, N, z, 0.5)

    def py():
        f = gpis.ferrari_canny
        t = time.perf_counter()
        for _ in range(calls):
            f(C, N, z, 0.5)
        return (time.perf_counter() - t) / calls

    py_s = median_of(3, py)
    cpp_s = median_of(3, lambda: gpis._native._ferrari_canny_seconds_in_cpp(C, N, z, 0.5, calls) / calls)
    return {"dim": dim, "calls": calls, "python_us": 1e6 * py_s, "cpp_us": 1e6 * cpp_s,
            "overhead_us": 1e6 * (py_s - cpp_s)}


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 4000
    out = {"benchmark": "python_module", "cpus": os.cpu_count(),
           "import_gpis_s": import_seconds(), "import_gpis_after_numpy_s": import_seconds("import numpy; "),
           "dense_fit": dense_fit(n), "ferrari_canny": [ferrari_canny(2), ferrari_canny(3)]}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
