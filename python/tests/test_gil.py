"""Long calls release the GIL, so two Python threads fit two models at once.

python/bench/gil_overlap.py runs two threads' dense fits (n = 1500, one BLAS and one OpenMP thread
per call) in a subprocess. The check: the fits of the two threads overlap in time, measured inside
C++ (steady clock). While the GIL is held during a call, another thread cannot even enter one, so
the overlap would be 0, however loaded the machine is. The wall-time ratio (issue 18's < 1.6x) is
a measurement, not a test: python/bench/bench_gil.py records it (docs/benchmarks.md).
"""
import json
import os
import pathlib
import subprocess
import sys

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "bench" / "gil_overlap.py"


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs 2 cores")
def test_two_threads_fit_in_parallel():
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, str(SCRIPT)], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    print(f"one thread {r['one']:.3f} s, two threads {r['two']:.3f} s, ratio {r['ratio']:.2f}; fits overlapping "
          f"{100 * r['overlap']:.0f}% of the time; load average {r['load']:.1f}")
    assert r["overlap"] > 0.5
