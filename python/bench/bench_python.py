"""Overhead of the gpis Python module against the same C++ calls (issue 18, "Must reach"):
  - a dense fit at n = 4000 (3-D, SE): gp.fit() timed in Python against the same fit() timed in
    C++ inside the module (GaussianProcess._fit_seconds_in_cpp), 5 of each interleaved, medians;
    and the same call timed outside (Python) and inside (C++), whose difference is the binding's
    own cost independent of run-to-run drift;
  - Ferrari-Canny per call: 2000 calls of gpis.ferrari_canny from a Python loop against 2000 calls
    of grasp::ferrari_canny in a C++ loop (_ferrari_canny_seconds_in_cpp), 7 blocks of each
    interleaved, medians; 2-D and 3-D grasps;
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

    # interleaved (Python, C++, Python, ...) so that drifts of a shared machine hit both alike
    py_runs, cpp_runs = [], []
    for _ in range(5):
        py_runs.append(py())
        cpp_runs.append(gp._fit_seconds_in_cpp())
    py_s, cpp_s = statistics.median(py_runs), statistics.median(cpp_runs)
    # The same call timed on both sides of the binding: Python around it, C++ inside it. The
    # difference is the binding's own cost (arguments, GIL release and re-acquisition, result).
    paired = []
    for _ in range(5):
        t = time.perf_counter()
        inner = gp._fit_seconds_in_cpp()
        paired.append(time.perf_counter() - t - inner)
    return {"paired_overhead_s": statistics.median(paired), "n": n, "dim": 3, "python_s": py_s, "cpp_s": cpp_s, "overhead_percent": 100 * (py_s - cpp_s) / cpp_s,
            "python_runs": py_runs, "cpp_runs": cpp_runs}


def ferrari_canny(dim, calls=2000):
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

    py_runs, cpp_runs = [], []
    for _ in range(7):  # interleaved blocks, medians
        py_runs.append(py())
        cpp_runs.append(gpis._native._ferrari_canny_seconds_in_cpp(C, N, z, 0.5, calls) / calls)
    py_s, cpp_s = statistics.median(py_runs), statistics.median(cpp_runs)
    return {"dim": dim, "calls": calls, "python_us": 1e6 * py_s, "cpp_us": 1e6 * cpp_s,
            "overhead_us": 1e6 * (py_s - cpp_s), "python_runs_us": [1e6 * x for x in py_runs],
            "cpp_runs_us": [1e6 * x for x in cpp_runs]}


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 4000
    out = {"benchmark": "python_module", "cpus": os.cpu_count(), "load_average": os.getloadavg()[0],
           "import_gpis_s": import_seconds(), "import_gpis_after_numpy_s": import_seconds("import numpy; "),
           "dense_fit": dense_fit(n), "ferrari_canny": [ferrari_canny(2), ferrari_canny(3)]}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
