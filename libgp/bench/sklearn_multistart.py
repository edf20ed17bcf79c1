#!/usr/bin/python3
"""scikit-learn reference for bench_lml's multi-start optimisation (benchmark only).

Same data (the CSV bench_lml writes), same model: zero mean, per-point noise
variance on the diagonal (alpha), kernel sigma_f^2 * RBF with ARD length scales,
the same bounds (sigma_f in [1e-3, 1e3], l in [1e-3, 1e3]), 1 + 7 starts.
Usage: sklearn_multistart.py data.csv  -> JSON on stdout
"""
import json
import sys
import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

data = np.genfromtxt(sys.argv[1], delimiter=",", names=True)
X = np.column_stack([data["x"], data["y"]])
y = data["f"]
noise_var = data["noise"] ** 2
kernel = ConstantKernel(1.0, (1e-6, 1e6)) * RBF([1.0, 1.0], (1e-3, 1e3))
gpr = GaussianProcessRegressor(kernel=kernel, alpha=noise_var, n_restarts_optimizer=7,
                               normalize_y=False, random_state=1)
t0 = time.perf_counter()
gpr.fit(X, y)
seconds = time.perf_counter() - t0
import sklearn
print(json.dumps({"sklearn": sklearn.__version__, "seconds": seconds,
                  "lml": float(gpr.log_marginal_likelihood_value_),
                  "theta": [float(t) for t in gpr.kernel_.theta]}, indent=2))
