"""Issue 18's GIL figure: two threads fitting at once against one (python/bench/gil_overlap.py),
five runs in fresh interpreters with OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1; prints JSON with
every run and the median ratio. Needs two free cores to mean anything: run it on a quiet machine.
Usage: PYTHONPATH=build/python /usr/bin/python3 python/bench/bench_gil.py"""
import json
import os
import pathlib
import statistics
import subprocess
import sys

SCRIPT = pathlib.Path(__file__).resolve().parent / "gil_overlap.py"


def main():
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    runs = [json.loads(subprocess.run([sys.executable, str(SCRIPT)], env=env, capture_output=True, text=True,
                                      check=True).stdout) for _ in range(5)]
    print(json.dumps({"runs": runs, "median_ratio": statistics.median(r["ratio"] for r in runs),
                      "median_overlap": statistics.median(r["overlap"] for r in runs)}, indent=1))


if __name__ == "__main__":
    main()
